"""Shared fixtures: the `flightschool` binary (the Rust reference) and small trained checkpoints."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def flightschool_bin():
    """The CLI built from the same tree: $FLIGHTSCHOOL_BIN, or the release build in the target dir."""
    path = os.environ.get("FLIGHTSCHOOL_BIN")
    if path is None:
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
        path = str(target / "release" / "flightschool")
    if not pathlib.Path(path).is_file():
        pytest.fail(f"{path}: no flightschool binary; run `cargo build --release` or set FLIGHTSCHOOL_BIN")
    return path


@pytest.fixture(scope="session")
def checkpoints(flightschool_bin, tmp_path_factory):
    """Three short training runs, one per action distribution: {kind: final.safetensors}."""
    cases = {
        "bernoulli": ["--total-steps", "4096"],
        "gaussian": ["--config", str(ROOT / "configs" / "landing2d-ppo-continuous.toml"),
                     "--total-steps", "4096"],
        "categorical": ["--config", str(ROOT / "configs" / "targets2d-ppo.toml"),
                        "--total-steps", "4096"],
    }
    out = {}
    base = tmp_path_factory.mktemp("runs")
    for kind, args in cases.items():
        run = base / kind
        subprocess.run(
            [flightschool_bin, "train", "--quiet", "--run-dir", str(run), *args,
             "--set", "train.eval_every=0", "--set", "train.eval_episodes=2"],
            check=True, stdout=subprocess.DEVNULL,
        )
        out[kind] = run / "final.safetensors"
    return out
