#!/usr/bin/env python3
"""Export check: `flightschool export` to ONNX and to C, run both outside flightschool, and match
what `flightschool act` computes to 1e-5.

For small trained checkpoints of every head kind (Bernoulli, categorical, Gaussian) and trunk
(tanh with observation normalisation, REINFORCE's LayerNorm/ReLU, a shared trunk), it exports
`--onnx` and `--c`, runs the ONNX model with `onnxruntime`, compiles the C policy with
`cc -std=c99 -Wall -Wextra -Werror -O2` and runs it, on the same random raw observations (some
far outside the training range, so the normaliser's clip is exercised), and requires the
deterministic actions to be equal and the distribution parameters and values to agree with
`act`'s to 1e-5. It also prints each export's file sizes, the C policy's flash footprint (code
plus weights, from `size`) and its time per call.

Usage: python3 tests/export_check.py [--bin target/release/flightschool] [--cc cc] [--keep DIR]
"""

import argparse
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import onnxruntime as ort

ROOT = pathlib.Path(__file__).resolve().parent.parent
TOL = 1e-5
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]

# A driver for the exported C policy: reads rows of observations from stdin and prints action,
# parameters and value per row; with `time N` it times N calls of flightschool_act instead.
DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "flightschool_policy.h"

int main(int argc, char **argv)
{
    float obs[FLIGHTSCHOOL_OBS_DIM], action[FLIGHTSCHOOL_ACTION_DIM];
    float params[FLIGHTSCHOOL_PARAMS_DIM], value;
    int i;
    if (argc == 3 && strcmp(argv[1], "time") == 0) {
        long n = atol(argv[2]), k;
        float sink = 0.0f;
        clock_t start;
        for (i = 0; i < FLIGHTSCHOOL_OBS_DIM; i++) {
            obs[i] = 0.1f * (float)(i % 7) - 0.3f;
        }
        start = clock();
        for (k = 0; k < n; k++) {
            obs[k % FLIGHTSCHOOL_OBS_DIM] += 1e-3f;
            flightschool_act(obs, action);
            sink += action[0];
        }
        printf("%.6g %g\n", (double)(clock() - start) / CLOCKS_PER_SEC / (double)n, sink);
        return 0;
    }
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
        printf("%.9g\n", value);
    }
}
"""


def run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], check=True, capture_output=True, text=True, **kw)


def train(binary, workdir, name, args):
    run_dir = workdir / name
    run([binary, "train", "--quiet", "--run-dir", run_dir, *args])
    return run_dir / "final.safetensors"


def observations(rng, obs_dim):
    """64 rows: most in [-1.5, 1.5], a few scaled far out to hit the normaliser's clip."""
    obs = rng.uniform(-1.5, 1.5, size=(64, obs_dim))
    obs[-8:] *= 40.0
    return obs.astype(np.float32)


def max_err(got, want, relative=False):
    got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    err = float(np.abs(got - want).max())
    return err / max(1.0, float(np.abs(want).max())) if relative else err


def compare(label, got_action, got_params, got_value, want):
    """Errors of one implementation against `act`'s output; prints one line; True when ok."""
    if got_action.shape == want["action"].shape:
        err_a = max_err(got_action, want["action"])
    else:
        err_a = float("inf")
    # Discrete actions must be identical; Gaussian ones (clipped means) agree to TOL.
    same_action = err_a == 0.0 if want["kind"] != "gaussian" else err_a <= TOL
    err_p = max_err(got_params, want["params"])
    err_v = max_err(got_value, want["value"], relative=True)
    ok = same_action and err_p <= TOL and err_v <= TOL
    print(f"  {'ok  ' if ok else 'FAIL'} {label:<5} max |Δaction| = {err_a:.1e}, "
          f"max |Δparams| = {err_p:.1e}, max relative |Δvalue| = {err_v:.1e}")
    return ok


def check_onnx(model, obs, want):
    sess = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    names = [o.name for o in sess.get_outputs()]
    out = dict(zip(names, sess.run(None, {"obs": obs})))
    # The batch dimension is dynamic: a batch of one must give the first row.
    one = dict(zip(names, sess.run(None, {"obs": obs[:1]})))
    assert one["action"].shape[0] == 1 and np.allclose(one["value"], out["value"][:1], atol=TOL)
    if want["kind"] == "gaussian":
        params = np.concatenate([out["mean"], out["std"]], axis=1)
        assert np.allclose(np.exp(out["log_std"]), out["std"], atol=TOL)
    else:
        params = out["probs"]
    return compare("onnx", out["action"], params, out["value"], want)


def build_c(cc, c_dir):
    (c_dir / "driver.c").write_text(DRIVER)
    run([cc, *CFLAGS, "-c", "flightschool_policy.c", "-o", "flightschool_policy.o"], cwd=c_dir)
    run([cc, *CFLAGS, "driver.c", "flightschool_policy.o", "-o", "driver", "-lm"], cwd=c_dir)
    return c_dir / "driver"


def check_c(driver, obs, want, action_dim, params_dim):
    text = "\n".join(" ".join(f"{v:.9g}" for v in row) for row in obs)
    out = run([driver], input=text).stdout
    rows = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    action = rows[:, :action_dim]
    params = rows[:, action_dim:action_dim + params_dim]
    value = rows[:, -1]
    return compare("c", action, params, value, want)


def flash_bytes(c_dir):
    """(code, weights) bytes of the compiled C policy: .text, and .rodata + .data."""
    try:
        out = run(["size", "-A", "flightschool_policy.o"], cwd=c_dir).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    sections = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            sections[parts[0]] = int(parts[1])
    code = sum(v for k, v in sections.items() if k.startswith(".text"))
    data = sum(v for k, v in sections.items() if k.startswith((".rodata", ".data")))
    return code, data


def time_per_call(driver):
    n = 1000
    while True:
        seconds = float(run([driver, "time", n]).stdout.split()[0])
        if seconds * n > 0.3 or n > 10_000_000:
            return seconds
        n *= 10


def check(binary, cc, ckpt, label, rng, report):
    out_dir = ckpt.parent / "export"
    onnx_path = out_dir / "policy.onnx"
    c_dir = out_dir / "c"
    run([binary, "export", ckpt, "--onnx", onnx_path, "--c", c_dir])
    inspect = run([binary, "inspect", ckpt]).stdout
    assert "exports to" in inspect and "onnx" in inspect, inspect

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    meta_obs_dim = sess.get_inputs()[0].shape[1]
    obs = observations(rng, meta_obs_dim)
    obs_file = out_dir / "obs.json"
    obs_file.write_text(json.dumps(obs.astype(np.float64).tolist()))
    ours = json.loads(run([binary, "act", ckpt, "--obs", obs_file]).stdout)
    kind = ours["kind"]
    key = "mean_then_std" if kind == "gaussian" else "probs"
    want = {
        "kind": kind,
        "action": np.array(ours["action"], dtype=np.float64),
        "params": np.array(ours[key], dtype=np.float64),
        "value": np.array(ours["value"], dtype=np.float64),
    }
    print(f"{label}: {kind}, {meta_obs_dim} observations, {want['action'].shape[1]} action "
          f"values, against `act` on {len(obs)} observations")
    ok = check_onnx(onnx_path, obs, want)
    driver = build_c(cc, c_dir)
    ok &= check_c(driver, obs, want, want["action"].shape[1], want["params"].shape[1])
    if report:
        sizes = {p.name: p.stat().st_size for p in [onnx_path, *sorted(c_dir.glob("flightschool_policy.[ch]"))]}
        flash = flash_bytes(c_dir)
        per_call = time_per_call(driver)
        files = ", ".join(f"{k} {v / 1024:.1f} KiB" for k, v in sizes.items())
        print(f"  sizes: {files}")
        if flash:
            print(f"  C flash: {flash[0]} B code + {flash[1]} B weights = "
                  f"{(flash[0] + flash[1]) / 1024:.1f} KiB; flightschool_act "
                  f"{per_call * 1e6:.2f} µs per call (-O2, this machine)")
    return ok


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", default=str(ROOT / "target" / "release" / "flightschool"))
    parser.add_argument("--cc", default="cc")
    parser.add_argument("--keep", help="keep the trained runs and exports in this folder")
    parser.add_argument("--no-report", action="store_true",
                        help="skip the sizes and timing (they need `size` and take a second)")
    args = parser.parse_args()
    rng = np.random.default_rng(11)
    quick = ["--total-steps", "4096", "--set", "train.eval_episodes=4"]
    cases = [
        ("landing2d-reinforce-layernorm-relu",
         ["--config", ROOT / "configs" / "landing2d-reinforce.toml", "--total-steps", "2000",
          "--set", "train.eval_episodes=4"]),
        ("landing2d-ppo-bernoulli", quick),
        ("landing2d-ppo-continuous-gaussian",
         ["--config", ROOT / "configs" / "landing2d-ppo-continuous.toml", *quick]),
        ("targets2d-ppo-categorical", ["--config", ROOT / "configs" / "targets2d-ppo.toml", *quick]),
        ("targets2d-ppo-categorical-shared-trunk",
         ["--config", ROOT / "configs" / "targets2d-ppo.toml", *quick,
          "--set", "policy.shared_trunk=true"]),
        ("hover3d-ppo-gaussian", ["--config", ROOT / "configs" / "hover3d-ppo.toml", *quick]),
        ("hover3d-sac-squashed",
         ["--config", ROOT / "configs" / "hover3d-sac.toml", *quick,
          "--set", "sac.learning_starts=1024"]),
        ("hover3d-td3-squashed",
         ["--config", ROOT / "configs" / "hover3d-td3.toml", *quick,
          "--set", "td3.learning_starts=1024"]),
    ]
    passed = failed = 0
    tmp = tempfile.mkdtemp(prefix="flightschool-export-")
    work = pathlib.Path(args.keep or tmp)
    work.mkdir(parents=True, exist_ok=True)
    try:
        for label, train_args in cases:
            ckpt = train(args.bin, work, label, train_args)
            try:
                ok = check(args.bin, args.cc, ckpt, label, rng, not args.no_report)
            except (subprocess.CalledProcessError, AssertionError) as e:
                detail = getattr(e, "stderr", None) or e
                print(f"  FAIL {label}: {detail}")
                ok = False
            passed += ok
            failed += not ok
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"export: {passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
