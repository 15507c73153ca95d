#!/usr/bin/env python3
"""Builds the zoo: trains every shipped training config (configs/*.toml except the sweeps) on
seed 1, copies each final policy to zoo/<config>.safetensors, evaluates it on 200 held-out
episodes (seed 0, deterministic actions) and writes zoo/index.toml and the table in
zoo/README.md from those evaluations.

Usage (from the repository root, after `cargo build --release`):

    python3 zoo/build.py --bin target/release/flightschool            # train and evaluate all
    python3 zoo/build.py --bin target/release/flightschool --runs DIR  # reuse runs in DIR/<config>/
    python3 zoo/build.py --bin target/release/flightschool --only hover3d-ppo

Runs go to checkpoints/zoo/<config>/ (or --runs). Python 3.11+ (tomllib), nothing else.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ZOO = os.path.join(ROOT, "zoo")
SEED = 1
EPISODES = 200
EVAL_SEED = 0
TABLE_START = "<!-- zoo table: written by zoo/build.py -->"
TABLE_END = "<!-- end of zoo table -->"


def shipped_configs():
    names = sorted(f[:-5] for f in os.listdir(os.path.join(ROOT, "configs"))
                   if f.endswith(".toml") and not f.startswith("sweep-"))
    return names


def world_of(name):
    with open(os.path.join(ROOT, "configs", name + ".toml"), "rb") as f:
        cfg = tomllib.load(f)
    return cfg.get("env", {}).get("name", "landing2d"), cfg.get("train", {}).get("algo", "ppo")


def run(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return out.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--runs", default=os.path.join(ROOT, "checkpoints", "zoo"),
                    help="folder of the training runs, one <config>/ each (reused if finished)")
    ap.add_argument("--only", action="append", default=[], help="just these configs")
    args = ap.parse_args()
    binary = os.path.abspath(args.bin)
    index_path = os.path.join(ZOO, "index.toml")
    entries = {}
    if os.path.exists(index_path):
        with open(index_path, "rb") as f:
            for e in tomllib.load(f).get("policy", []):
                entries[e["config"]] = e
    for name in shipped_configs():
        if args.only and name not in args.only:
            continue
        run_dir = os.path.join(args.runs, name)
        final = os.path.join(run_dir, "final.safetensors")
        train_s = None
        if not os.path.exists(final):
            start = time.time()
            run([binary, "train", "--quiet", "--force", "--config", f"configs/{name}.toml",
                 "--seed", str(SEED), "--run-dir", run_dir])
            train_s = time.time() - start
        dest = os.path.join(ZOO, name + ".safetensors")
        shutil.copyfile(final, dest)
        report = json.loads(run([binary, "eval", "--quiet", dest, "--episodes", str(EPISODES),
                                 "--seed", str(EVAL_SEED), "--json"]))
        world, algo = world_of(name)
        # waypoints3d is scored by targets per 30 s episode; the Monte Carlo table, which never
        # finishes targets2d (the study's local optimum), by targets per episode.
        measure = "targets" if world == "waypoints3d" or algo == "mc" else "success"
        figure = report["mean_targets"] if measure == "targets" else report["success_rate"]
        with open(os.path.join(run_dir, "config.toml"), "rb") as f:
            steps = tomllib.load(f)["train"]["total_steps"]
        entry = {
            "config": name,
            "file": name + ".safetensors",
            "world": world,
            "algo": algo,
            "seed": SEED,
            "env_steps": steps,
            "measure": measure,
            "figure": round(figure, 4),
            "episodes": EPISODES,
            "bytes": os.path.getsize(dest),
        }
        if train_s is not None:
            entry["train_s"] = round(train_s, 1)
        elif name in entries and "train_s" in entries[name]:
            entry["train_s"] = entries[name]["train_s"]
        entries[name] = entry
        print(f"{name}: {measure} {figure:.3f}")
    write_index(index_path, [entries[k] for k in sorted(entries)])
    write_table([entries[k] for k in sorted(entries)])


def write_index(path, entries):
    lines = ["# The zoo's policies and what each scored: written by zoo/build.py; tests/zoo.rs",
             "# checks every policy against its figure on a quick held-out evaluation.", ""]
    for e in entries:
        lines.append("[[policy]]")
        for k, v in e.items():
            lines.append(f"{k} = {json.dumps(v)}")
        lines.append("")
    with open(path, "w") as f:
        f.write("\n".join(lines))


def write_table(entries):
    rows = ["| policy | world | algorithm | trained | held-out score (200 episodes) | size |",
            "|---|---|---|---|---|---:|"]
    for e in entries:
        if e["measure"] == "targets":
            per = "30 s" if e["world"] == "waypoints3d" else "episode"
            score = f"{e['figure']:.2f} targets per {per}"
        else:
            score = f"{100 * e['figure']:.1f}% success"
        rows.append(f"| [`{e['file']}`]({e['file']}) | `{e['world']}` | {e['algo']} | "
                    f"[`configs/{e['config']}.toml`](../configs/{e['config']}.toml), seed "
                    f"{e['seed']}, {e['env_steps']:,} env steps | {score} | "
                    f"{e['bytes'] / 1024:.0f} KiB |")
    total = sum(e["bytes"] for e in entries)
    rows.append(f"| all {len(entries)} | | | | | {total / 1024:.0f} KiB |")
    readme = os.path.join(ZOO, "README.md")
    with open(readme) as f:
        text = f.read()
    a, b = text.index(TABLE_START), text.index(TABLE_END)
    text = text[:a + len(TABLE_START)] + "\n" + "\n".join(rows) + "\n" + text[b:]
    with open(readme, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
