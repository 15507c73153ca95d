//! The crate's layers, checked: every `crate::<module>` a source file names must sit in a lower
//! layer than the file's own top-level module (or be that module). An upward import, or two
//! modules of one layer importing each other, fails this test with the file and the line.
//!
//! The table below is the one place the layers are written down; docs/development.md explains
//! them. A new top-level module must be added to it (the test fails until it is).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Top-level modules by layer, highest first. A module may import modules of later rows only.
const LAYERS: &[&[&str]] = &[
    // the command line, then the commands' bodies
    &["cli"],
    &["commands"],
    // whole jobs: sweeps and the benchmark run training
    &["sweep", "bench"],
    // training: the one entry, then the tabular trainer it hands `mc` to
    &["train"],
    &["tabular"],
    // the run directory, the memory estimate (needs the worlds), policy export
    &["run_dir", "memory", "export"],
    // the robustness grid (flies checkpoints and controllers through eval, draws its chart)
    &["robustness"],
    // algorithms, pictures and the classical controllers
    &["algos", "viz", "control"],
    // held-out evaluation, checkpoints
    &["eval", "checkpoint", "tensorboard"],
    // the metrics log
    &["metrics"],
    // networks and worlds: siblings, neither imports the other
    &["policy", "worlds"],
    // the bottom: configuration, threads, progress bars, training snapshots, files
    &["config", "parallel", "progress", "snapshot"],
    &["spaces", "fsio"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|row| row.contains(&module))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level modules a line names as `crate::<module>`, including grouped
/// `use crate::{a, b::c}` imports.
fn crate_modules(line: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut found = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("crate::") {
        let after = &rest[at + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            // The group ends at its matching brace.
            let mut open = 0i32;
            let end = group
                .char_indices()
                .find(|&(_, ch)| {
                    match ch {
                        '{' => open += 1,
                        '}' => open -= 1,
                        _ => {}
                    }
                    open < 0
                })
                .map_or(group.len(), |(i, _)| i);
            // Only the first segment of each item names a module: `a::b, c` → a, c.
            let mut depth = 0;
            let mut start = true;
            for (i, ch) in group[..end].char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if start && (c.is_ascii_alphanumeric() || c == '_') => {
                        found.push(ident(&group[i..]));
                        start = false;
                    }
                    c if !c.is_whitespace() => start = false,
                    _ => {}
                }
            }
        } else {
            let name = ident(after);
            if !name.is_empty() {
                found.push(name);
            }
        }
        rest = after;
    }
    found
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut problems = Vec::new();
    let mut graph: BTreeMap<String, std::collections::BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let own = first.trim_end_matches(".rs").to_string();
        if own == "lib" || own == "main" {
            continue;
        }
        let Some(own_layer) = layer_of(&own) else {
            problems.push(format!(
                "src/{}: module `{own}` is in no layer of tests/layers.rs",
                rel.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for target in crate_modules(code) {
                if target == own {
                    continue;
                }
                graph.entry(own.clone()).or_default().insert(target.clone());
                match layer_of(&target) {
                    Some(l) if l > own_layer => {}
                    Some(_) => problems.push(format!(
                        "src/{}:{}: `{own}` imports `crate::{target}`, which is not in a lower layer",
                        rel.display(),
                        n + 1
                    )),
                    None => problems.push(format!(
                        "src/{}:{}: `crate::{target}` is in no layer of tests/layers.rs",
                        rel.display(),
                        n + 1
                    )),
                }
            }
        }
    }
    for (module, targets) in &graph {
        eprintln!(
            "{module} → {}",
            targets.iter().cloned().collect::<Vec<_>>().join(", ")
        );
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

#[test]
fn the_import_scanner_reads_grouped_and_nested_paths() {
    assert_eq!(crate_modules("use crate::config::Config;"), ["config"]);
    assert_eq!(
        crate_modules("use crate::{config::{Config, EnvName}, worlds::World, eval};"),
        ["config", "worlds", "eval"]
    );
    assert_eq!(
        crate_modules("let w = crate::worlds::make_world(&crate::config::Config::default());"),
        ["worlds", "config"]
    );
    assert!(crate_modules("use super::x;").is_empty());
}
