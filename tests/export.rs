//! `flightschool export`: for every head kind (Bernoulli, categorical, Gaussian) and trunk
//! (tanh with observation normalisation, LayerNorm/ReLU, a shared trunk), the exported forward
//! pass, the C policy compiled with `cc -std=c99 -Wall -Wextra -Werror -O2`, and the ONNX model's
//! structure match the policy itself; bad input gets one clear line. (The ONNX model is run by
//! Python's onnxruntime in `tests/export_check.py`, in CI.)

mod cli_support;
use cli_support::bin;

use flightschool::checkpoint::{read, save_policy, POLICY_FORMAT};
use flightschool::config::Config;
use flightschool::export::{self, c, PolicyGraph};
use flightschool::policy::ActorCritic;
use flightschool::worlds::make_world;
use onnx_protobuf::tensor_shape_proto::dimension;
use onnx_protobuf::{type_proto, Message, ModelProto};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::Command;

const TOL: f32 = 1e-5;

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("export", name)
}

/// The policy kinds: (label, shipped config, extra overrides).
const CASES: &[(&str, &str, &[&str])] = &[
    ("bernoulli-tanh-obsnorm", "landing2d-ppo.toml", &[]),
    ("bernoulli-layernorm-relu", "landing2d-reinforce.toml", &[]),
    ("gaussian-landing2d", "landing2d-ppo-continuous.toml", &[]),
    ("gaussian-hover3d", "hover3d-ppo.toml", &[]),
    ("categorical", "targets2d-ppo.toml", &[]),
    ("squashed-sac-hover3d", "hover3d-sac.toml", &[]),
    ("squashed-td3-hover3d", "hover3d-td3.toml", &[]),
    (
        "categorical-shared-trunk",
        "targets2d-ppo.toml",
        &["policy.shared_trunk=true"],
    ),
];

/// A policy of `config_file` with PyTorch-style random weights and biases (so logits are far
/// from 0 and biases non-zero) and, when it normalises, non-trivial statistics; saved to `dir`.
fn make_policy(config_file: &str, extra: &[&str], dir: &Path) -> (ActorCritic, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(config_file);
    let mut overrides = vec!["policy.init=\"torch\"".to_string()];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    let config = Config::load(Some(&path), &overrides).unwrap();
    let world = make_world(&config);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut policy = ActorCritic::for_algo(
        &config.policy,
        config.train.algo,
        world.obs_dim(),
        &world.action_space(),
        &mut rng,
    )
    .unwrap();
    if policy.obs_norm.is_some() {
        let d = policy.obs_dim;
        let mean: Vec<f32> = (0..d).map(|_| rng.random_range(-2.0..2.0)).collect();
        let var: Vec<f32> = (0..d).map(|_| rng.random_range(0.01..4.0)).collect();
        policy.set_tensor("obs_norm.mean", &mean).unwrap();
        policy.set_tensor("obs_norm.var", &var).unwrap();
    }
    let ckpt = dir.join("policy.safetensors");
    save_policy(&ckpt, &policy, &config, 1234).unwrap();
    (policy, ckpt)
}

/// Random raw observations, some far out so the normaliser's clip is exercised.
fn observations(obs_dim: usize, rows: usize) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    (0..rows * obs_dim)
        .map(|i| {
            let x: f32 = rng.random_range(-1.5..1.5);
            if i >= (rows - 4) * obs_dim {
                40.0 * x
            } else {
                x
            }
        })
        .collect()
}

/// What the policy itself computes: per row (action, params, value).
fn reference(policy: &mut ActorCritic, raw: &[f32]) -> Vec<(Vec<f32>, Vec<f32>, f32)> {
    let mut obs = Vec::new();
    policy.prepare_obs(raw, false, &mut obs);
    let (params, values) = policy.distribution(&obs).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actions = policy.act(&obs, true, &mut rng).unwrap().actions;
    policy.clip_actions(&mut actions);
    let w = policy.action_width();
    actions
        .chunks(w)
        .zip(params)
        .zip(values)
        .map(|((a, p), v)| (a.to_vec(), p, v))
        .collect()
}

fn assert_close(label: &str, what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{label}: {what} length");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= TOL, "{label}: {what} {got:?} vs {want:?}");
    }
}

fn assert_row(label: &str, got: (&[f32], &[f32], f32), want: &(Vec<f32>, Vec<f32>, f32)) {
    assert_close(label, "action", got.0, &want.0);
    assert_close(label, "params", got.1, &want.1);
    let scale = want.2.abs().max(1.0);
    assert!(
        (got.2 - want.2).abs() / scale <= TOL,
        "{label}: value {} vs {}",
        got.2,
        want.2
    );
}

#[test]
fn the_exported_forward_pass_matches_the_policy_for_every_kind() {
    for (label, file, extra) in CASES {
        let dir = scratch(label);
        let (mut policy, ckpt) = make_policy(file, extra, &dir);
        let graph = PolicyGraph::from_checkpoint(&read(&ckpt, POLICY_FORMAT).unwrap()).unwrap();
        assert_eq!(graph.obs_norm.is_some(), policy.obs_norm.is_some());
        assert_eq!(!graph.trunk.is_empty(), label.contains("shared-trunk"));
        let raw = observations(policy.obs_dim, 32);
        let want = reference(&mut policy, &raw);
        for (row, w) in raw.chunks(policy.obs_dim).zip(&want) {
            let f = graph.forward(row);
            assert_row(label, (&f.action, &f.params, f.value), w);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

const DRIVER: &str = r#"
#include <stdio.h>
#include "flightschool_policy.h"
int main(void)
{
    float obs[FLIGHTSCHOOL_OBS_DIM], action[FLIGHTSCHOOL_ACTION_DIM];
    float params[FLIGHTSCHOOL_PARAMS_DIM], value;
    int i;
    for (;;) {
        for (i = 0; i < FLIGHTSCHOOL_OBS_DIM; i++) {
            if (scanf("%f", &obs[i]) != 1) {
                return 0;
            }
        }
        flightschool_act(obs, action);
        flightschool_distribution(obs, params, &value);
        for (i = 0; i < FLIGHTSCHOOL_ACTION_DIM; i++) {
            printf("%.9g ", action[i]);
        }
        for (i = 0; i < FLIGHTSCHOOL_PARAMS_DIM; i++) {
            printf("%.9g ", params[i]);
        }
        flightschool_distribution(obs, params, 0);
        printf("%.9g\n", value);
    }
}
"#;

fn cc(dir: &Path, args: &[&str]) {
    let out = Command::new("cc")
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"])
        .args(args)
        .current_dir(dir)
        .output()
        .expect("a C compiler `cc` on PATH");
    assert!(
        out.status.success(),
        "cc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_c_policy_compiles_warning_free_and_matches_the_policy() {
    for (label, file, extra) in CASES {
        let dir = scratch(&format!("c-{label}"));
        let (mut policy, ckpt) = make_policy(file, extra, &dir);
        let c_dir = dir.join("c");
        let written = export::export(&ckpt, None, Some(&c_dir)).unwrap();
        assert_eq!(written.files.len(), 2);
        let source = std::fs::read_to_string(c_dir.join(c::SOURCE_NAME)).unwrap();
        assert!(!source.contains("malloc"), "{label}: no allocation");
        assert!(
            source.contains("static const float"),
            "{label}: const weights"
        );
        std::fs::write(c_dir.join("driver.c"), DRIVER).unwrap();
        cc(&c_dir, &["-c", c::SOURCE_NAME, "-o", "policy.o"]);
        cc(&c_dir, &["driver.c", "policy.o", "-o", "driver", "-lm"]);

        let raw = observations(policy.obs_dim, 32);
        let want = reference(&mut policy, &raw);
        let input: String = raw
            .chunks(policy.obs_dim)
            .map(|r| {
                r.iter()
                    .map(|v| format!("{v:e}"))
                    .collect::<Vec<_>>()
                    .join(" ")
                    + "\n"
            })
            .collect();
        let mut child = Command::new(c_dir.join("driver"))
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        use std::io::Write;
        child
            .stdin
            .take()
            .unwrap()
            .write_all(input.as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let text = String::from_utf8(out.stdout).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), want.len(), "{label}: one line per observation");
        let (aw, pw) = (
            written.graph.head.action_dim(),
            written.graph.head.params_dim(),
        );
        for (line, w) in lines.iter().zip(&want) {
            let v: Vec<f32> = line
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            assert_eq!(v.len(), aw + pw + 1, "{label}: {line}");
            assert_row(label, (&v[..aw], &v[aw..aw + pw], v[aw + pw]), w);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn the_onnx_model_has_opset_13_a_dynamic_batch_and_the_checkpoint_weights() {
    for (label, file, extra) in CASES {
        let dir = scratch(&format!("onnx-{label}"));
        let (policy, ckpt) = make_policy(file, extra, &dir);
        let path = dir.join("policy.onnx");
        export::export(&ckpt, Some(&path), None).unwrap();
        let model = ModelProto::parse_from_bytes(&std::fs::read(&path).unwrap()).unwrap();
        assert!(model
            .opset_import
            .iter()
            .any(|o| o.domain.is_empty() && o.version >= 13));
        let graph = model.graph.as_ref().unwrap();
        let dims = |v: &onnx_protobuf::ValueInfoProto| -> Vec<Option<i64>> {
            let Some(type_proto::Value::TensorType(t)) = &v.type_.value else {
                panic!("{label}: {} is not a tensor", v.name)
            };
            t.shape
                .dim
                .iter()
                .map(|d| match &d.value {
                    Some(dimension::Value::DimValue(n)) => Some(*n),
                    _ => None,
                })
                .collect()
        };
        assert_eq!(graph.input.len(), 1);
        assert_eq!(graph.input[0].name, "obs");
        assert_eq!(
            dims(&graph.input[0]),
            vec![None, Some(policy.obs_dim as i64)]
        );
        let outputs: Vec<&str> = graph.output.iter().map(|o| o.name.as_str()).collect();
        let expected: &[&str] = if file.contains("continuous") || file.contains("hover3d") {
            &["action", "mean", "log_std", "std", "value"]
        } else {
            &["action", "logits", "probs", "value"]
        };
        assert_eq!(outputs, expected, "{label}");
        for o in &graph.output {
            assert_eq!(dims(o)[0], None, "{label}: {} has a dynamic batch", o.name);
        }
        // Every output is produced by a node, and every node input exists.
        let mut known: std::collections::BTreeSet<&str> =
            graph.initializer.iter().map(|t| t.name.as_str()).collect();
        known.insert("obs");
        for node in &graph.node {
            for i in &node.input {
                assert!(
                    known.contains(i.as_str()),
                    "{label}: {} reads unknown {i}",
                    node.name
                );
            }
            known.extend(node.output.iter().map(String::as_str));
        }
        assert!(outputs.iter().all(|o| known.contains(o)));
        // The weights are the checkpoint's, under the checkpoint's names.
        for (name, tensor) in policy.named_tensors().unwrap() {
            if name.starts_with("obs_norm") || name == "policy.log_std" {
                continue;
            }
            let init = graph
                .initializer
                .iter()
                .find(|t| t.name == name)
                .unwrap_or_else(|| panic!("{label}: no initializer {name}"));
            let values: Vec<f32> = tensor.flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!(init.float_data, values, "{label}: {name}");
            let dims: Vec<i64> = tensor.dims().iter().map(|&d| d as i64).collect();
            assert_eq!(init.dims, dims, "{label}: {name}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn the_command_line_exports_inspect_tells_and_bad_input_gets_one_line() {
    let dir = scratch("cli");
    let (_, ckpt) = make_policy("hover3d-ppo.toml", &[], &dir);
    let out = bin()
        .arg("export")
        .arg(&ckpt)
        .arg("--onnx")
        .arg(dir.join("out/policy.onnx"))
        .arg("--c")
        .arg(dir.join("out/c"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("policy.onnx") && stdout.contains(c::HEADER_NAME),
        "{stdout}"
    );
    assert!(dir.join("out/policy.onnx").is_file());
    assert!(dir.join("out/c").join(c::SOURCE_NAME).is_file());

    let out = bin().arg("inspect").arg(&ckpt).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("exports to") && stdout.contains("onnx") && stdout.contains("C99"),
        "{stdout}"
    );

    // Neither target: refused by the argument parser.
    let out = bin().arg("export").arg(&ckpt).output().unwrap();
    assert!(!out.status.success());
    // A missing file, and a file that is not a checkpoint: one line naming the file.
    for bad in [dir.join("missing.safetensors"), dir.join("out/policy.onnx")] {
        let out = bin()
            .arg("export")
            .arg(&bad)
            .arg("--onnx")
            .arg(dir.join("x.onnx"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(stderr.contains(&*bad.display().to_string()), "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
