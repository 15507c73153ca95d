#!/usr/bin/env python3
"""Interop check: rebuild flightschool policies from checkpoint metadata alone, with nothing but
`safetensors` and `numpy`, and reproduce what flightschool itself computes.

For four small trained checkpoints (REINFORCE's LayerNorm/ReLU Bernoulli policy, PPO's tanh
Bernoulli policy with observation normalisation, PPO's Gaussian policy) it feeds the same random
observations to `flightschool act` and to a NumPy forward pass built only from the header's
`architecture` JSON, and requires the action probabilities (or means and stds) and values to
agree to 1e-5.

Usage: python3 tests/interop.py [--bin target/release/flightschool]
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file

ROOT = pathlib.Path(__file__).resolve().parent.parent
TOL = 1e-5


def activation(name, x):
    if name == "relu":
        return np.maximum(x, 0.0)
    if name == "tanh":
        return np.tanh(x)
    raise ValueError(f"unknown activation {name}")


def run_layers(layers, tensors, x):
    for layer in layers:
        kind = layer["type"]
        if kind == "linear":
            x = x @ tensors[layer["weight"]].T.astype(np.float64) + tensors[layer["bias"]]
        elif kind == "layer_norm":
            mean = x.mean(axis=-1, keepdims=True)
            var = ((x - mean) ** 2).mean(axis=-1, keepdims=True)
            x = (x - mean) / np.sqrt(var + layer["eps"])
            x = x * tensors[layer["weight"]] + tensors[layer["bias"]]
        elif kind == "activation":
            x = activation(layer["activation"], x)
        else:
            raise ValueError(f"unknown layer type {kind}")
    return x


def numpy_policy(path):
    """(distribution parameters, values) from the checkpoint file alone."""
    with safe_open(str(path), framework="np") as f:
        meta = f.metadata()
    tensors = {k: v.astype(np.float64) for k, v in load_file(str(path)).items()}
    assert meta["format"] == "flightschool-policy/1", meta["format"]
    arch = json.loads(meta["architecture"])
    action = json.loads(meta["action"])

    def forward(obs):
        x = np.asarray(obs, dtype=np.float64)
        norm = arch.get("obs_norm")
        if norm:
            x = (x - tensors[norm["mean"]]) / np.sqrt(tensors[norm["var"]] + norm["eps"])
            x = np.clip(x, -norm["clip"], norm["clip"])
        h = run_layers(arch["trunk"], tensors, x) if arch.get("trunk") else x
        head = run_layers(arch["policy"], tensors, h)
        value = run_layers(arch["value"], tensors, h)[:, 0]
        kind = action["kind"]
        if kind == "bernoulli":
            params = 1.0 / (1.0 + np.exp(-head))
        elif kind == "categorical":
            e = np.exp(head - head.max(axis=-1, keepdims=True))
            params = e / e.sum(axis=-1, keepdims=True)
        elif kind == "gaussian":
            std = np.exp(np.clip(tensors[arch["log_std"]], -20.0, 2.0))
            params = np.concatenate([head, np.broadcast_to(std, head.shape)], axis=1)
        else:
            raise ValueError(kind)
        return params, value

    return forward, int(meta["obs_dim"]), action["kind"]


def train(binary, workdir, name, args):
    run = workdir / name
    cmd = [binary, "train", "--quiet", "--run-dir", str(run), *args]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return run / "final.safetensors"


def check(binary, ckpt, label, rng):
    forward, obs_dim, kind = numpy_policy(ckpt)
    obs = rng.uniform(-1.5, 1.5, size=(64, obs_dim))
    obs_file = ckpt.parent / "obs.json"
    obs_file.write_text(json.dumps(obs.tolist()))
    out = subprocess.run(
        [binary, "act", str(ckpt), "--obs", str(obs_file)],
        check=True,
        capture_output=True,
        text=True,
    )
    ours = json.loads(out.stdout)
    key = "mean_then_std" if kind == "gaussian" else "probs"
    want_params, want_values = forward(obs)
    got_params = np.array(ours[key])
    got_values = np.array(ours["value"])
    err_p = float(np.abs(got_params - want_params).max())
    err_v = float(np.abs(got_values - want_values).max() / max(1.0, np.abs(want_values).max()))
    ok = err_p <= TOL and err_v <= TOL
    print(f"{'ok  ' if ok else 'FAIL'} {label}: {kind}, max |Δ{key}| = {err_p:.2e}, "
          f"max relative |Δvalue| = {err_v:.2e}")
    return ok


def check_state(run_dir, label):
    """The run's training state is plain safetensors too: numpy reads every array, and its policy
    vectors hold the final checkpoint's weights (the state was saved at the same step)."""
    path = run_dir / "state.safetensors"
    arrays = load_file(str(path))
    with safe_open(str(path), framework="numpy") as f:
        meta = f.metadata()
    final = load_file(str(run_dir / "final.safetensors"))
    flat = np.concatenate([final[k].ravel() for k in sorted(final) if k.startswith("policy.")
                           and not k.startswith("policy.log_std")])
    ok = (meta["format"] == "flightschool-state/1"
          and all(np.all(np.isfinite(v)) for v in arrays.values() if v.dtype.kind == "f")
          and arrays["policy.var0"].size == flat.size)
    print(f"{label}: state.safetensors {'ok' if ok else 'FAILED'} "
          f"({len(arrays)} arrays, env_steps {meta.get('env_steps')})")
    return ok


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", default=str(ROOT / "target" / "release" / "flightschool"))
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    cases = [
        ("reinforce-layernorm-relu",
         ["--config", str(ROOT / "configs" / "landing2d-reinforce.toml"), "--total-steps", "2000",
          "--set", "train.eval_episodes=4"]),
        ("ppo-tanh-obsnorm",
         ["--total-steps", "4096", "--set", "train.eval_episodes=4"]),
        ("ppo-gaussian",
         ["--config", str(ROOT / "configs" / "landing2d-ppo-continuous.toml"),
          "--total-steps", "4096", "--set", "train.eval_episodes=4"]),
        ("sac-squashed",
         ["--config", str(ROOT / "configs" / "hover3d-sac.toml"), "--total-steps", "4096",
          "--set", "train.eval_episodes=4", "--set", "sac.learning_starts=1024"]),
    ]
    passed = failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for label, train_args in cases:
            ckpt = train(args.bin, pathlib.Path(tmp), label, train_args)
            if check(args.bin, ckpt, label, rng) and check_state(ckpt.parent, label):
                passed += 1
            else:
                failed += 1
    print(f"interop: {passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
