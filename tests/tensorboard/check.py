#!/usr/bin/env python3
"""TensorBoard's own event reader against flightschool's metrics.csv.

Trains a short run of each network algorithm (PPO, A2C and REINFORCE on landing2d, SAC and TD3
on hover3d), each with a held-out evaluation every few updates, then reads the run directory
with TensorBoard's `EventAccumulator` and checks that:

- every Stable-Baselines3 tag the docs list is there (`rollout/ep_rew_mean`, ...,
  `eval/success_rate`, `time/fps`), plus the off-policy ones for SAC and TD3;
- each tag has one value per metrics row (per evaluated row for `eval/*`), at the row's env step,
  equal to the metrics.csv cell to the cell's printed precision;
- a run killed with SIGKILL and resumed reads as one run: its steps increase without repeats,
  and its values equal metrics.csv's (the killed session's rows past the last state dropped).

Usage: python3 tests/tensorboard/check.py --bin target/release/flightschool
Needs `pip install tensorboard`.
"""

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
import time

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# tag -> (metrics.csv column, sign): the value TensorBoard holds is sign * the cell.
SB3_TAGS = {
    "rollout/ep_rew_mean": ("mean_return", 1),
    "rollout/ep_len_mean": ("mean_length", 1),
    "rollout/success_rate": ("success_rate", 1),
    "train/policy_loss": ("policy_loss", 1),
    "train/value_loss": ("value_loss", 1),
    "train/entropy_loss": ("entropy", -1),
    "train/approx_kl": ("approx_kl", 1),
    "train/clip_fraction": ("clip_fraction", 1),
    "train/learning_rate": ("learning_rate", 1),
    "eval/mean_reward": ("eval_mean_return", 1),
    "eval/success_rate": ("eval_success_rate", 1),
    "time/fps": ("steps_per_second", 1),
}
OFF_POLICY_TAGS = {
    "train/actor_loss": ("policy_loss", 1),
    "train/critic_loss": ("value_loss", 1),
    "train/q_value": ("q_value", 1),
    "train/buffer_size": ("buffer_size", 1),
}
SAC_TAGS = {"train/ent_coef": ("temperature", 1)}

TINY = ["--set", "train.eval_episodes=4", "--set", "train.checkpoint_every=0"]
RUNS = [
    # (label, config, extra args, extra tags)
    ("ppo", "configs/landing2d-ppo.toml",
     ["--total-steps", "12288", "--set", "train.eval_every=4096"], {}),
    ("a2c", "configs/landing2d-a2c.toml",
     ["--total-steps", "6000", "--set", "train.eval_every=2000"], {}),
    ("reinforce", "configs/landing2d-reinforce.toml",
     ["--total-steps", "6000", "--set", "train.eval_every=2000"], {}),
    ("sac", "configs/hover3d-sac.toml",
     ["--total-steps", "3000", "--set", "train.eval_every=1000", "--set", "sac.learning_starts=500"],
     {**OFF_POLICY_TAGS, **SAC_TAGS}),
    ("td3", "configs/hover3d-td3.toml",
     ["--total-steps", "3000", "--set", "train.eval_every=1000", "--set", "td3.learning_starts=500"],
     OFF_POLICY_TAGS),
]


def tolerance(cell):
    """Half a unit of the cell's last printed digit, plus float32 rounding."""
    text = cell.lower()
    if "e" in text:
        mantissa, exp = text.split("e")
        decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
        return 0.5 * 10 ** (int(exp) - decimals) + 1e-6 * abs(float(cell))
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10 ** (-decimals) + 1e-6 * abs(float(cell))


def check_run(run_dir, tags, label):
    with open(os.path.join(run_dir, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    acc.Reload()
    found = set(acc.Tags()["scalars"])
    missing = sorted(set(tags) - found)
    if missing:
        sys.exit(f"{label}: tags missing from the event file: {missing} (found {sorted(found)})")
    checked = 0
    for tag, (column, sign) in tags.items():
        events = acc.Scalars(tag)
        expected = [(int(r["env_steps"]), r[column]) for r in rows if r[column] != ""]
        if len(events) != len(expected):
            sys.exit(f"{label}: {tag}: {len(events)} values, metrics.csv has {len(expected)} "
                     f"rows with {column}")
        for ev, (step, cell) in zip(events, expected):
            want = sign * float(cell)
            if ev.step != step or not math.isclose(ev.value, want, rel_tol=0, abs_tol=tolerance(cell)):
                sys.exit(f"{label}: {tag} at step {ev.step}: {ev.value!r}, metrics.csv has "
                         f"{cell!r} ({column}) at step {step}")
            checked += 1
    return checked, len(rows)


def train(bin_path, run_dir, config, extra):
    cmd = [bin_path, "train", "--quiet", "--config", os.path.join(ROOT, config),
           "--run-dir", run_dir, *TINY, *extra]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stderr}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True, help="the flightschool binary")
    args = ap.parse_args()
    bin_path = os.path.abspath(args.bin)
    with tempfile.TemporaryDirectory() as tmp:
        for label, config, extra, more in RUNS:
            run_dir = os.path.join(tmp, label)
            train(bin_path, run_dir, config, extra)
            values, rows = check_run(run_dir, {**SB3_TAGS, **more}, label)
            print(f"{label}: {len(SB3_TAGS) + len(more)} tags, {values} values equal to "
                  f"metrics.csv's {rows} rows")
        # A run killed with SIGKILL after its first saved states, then resumed: the rows past
        # the last state are written again, and TensorBoard must drop the killed session's copies
        # of them (a session-start event), so that the series equals metrics.csv.
        run_dir = os.path.join(tmp, "resumed")
        cmd = [bin_path, "train", "--quiet", "--config",
               os.path.join(ROOT, "configs/landing2d-ppo.toml"), "--run-dir", run_dir,
               "--total-steps", "40960", "--set", "train.checkpoint_every=4096",
               "--set", "train.eval_every=0", "--set", "train.eval_episodes=4"]
        child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        metrics = os.path.join(run_dir, "metrics.csv")
        deadline = time.time() + 120
        while time.time() < deadline and child.poll() is None:
            if os.path.exists(os.path.join(run_dir, "state.safetensors")) and os.path.exists(metrics):
                with open(metrics) as f:
                    if sum(1 for _ in f) > 7:  # header + 6 rows: past the state at 4096 steps
                        break
            time.sleep(0.02)
        killed = child.poll() is None
        child.kill()
        child.wait()
        out = subprocess.run([bin_path, "train", "--quiet", "--resume", run_dir],
                             capture_output=True, text=True, cwd=ROOT)
        if out.returncode != 0:
            sys.exit(f"resume failed:\n{out.stderr}")
        files = [f for f in os.listdir(run_dir) if f.startswith("events.out.tfevents.")]
        values, rows = check_run(run_dir, {k: v for k, v in SB3_TAGS.items()
                                           if not k.startswith("eval/")}, "resumed")
        acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
        acc.Reload()
        steps = [e.step for e in acc.Scalars("rollout/ep_rew_mean")]
        if steps != sorted(set(steps)):
            sys.exit(f"resumed: steps repeat or go back: {steps}")
        print(f"resumed ({'killed mid-run' if killed else 'finished before the kill'}): "
              f"{rows} rows over {len(files)} event files, one increasing series")


if __name__ == "__main__":
    main()
