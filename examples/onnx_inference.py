"""Flies a policy exported to ONNX (`flightschool export CKPT --onnx FILE`) in its world through
onnxruntime, and prints its success rate.

    pip install onnxruntime ./python
    cargo run --release -- export checkpoints/hover3d-ppo-s1/best.safetensors --onnx hover3d.onnx
    python examples/onnx_inference.py --onnx hover3d.onnx --episodes 100

The graph takes raw observations (`obs`, `[batch, obs_dim]` float32: the observation
normaliser is inside it) and its first output, `action`, is the deterministic action as the
world takes it (docs/export.md). By default the world and its config are the training run's,
from the model's metadata (`config`), flown with training-only curricula off as `flightschool
eval` does; `--config FILE` or `--world NAME` (its default config) fly it elsewhere.
"""

import argparse

import numpy as np
import onnxruntime as ort
from gymnasium import spaces

from flightschool import FlightschoolEnv


def main():
    parser = argparse.ArgumentParser(description="fly an exported ONNX policy")
    parser.add_argument("--onnx", required=True, help="the exported model")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--config", help="a TOML config instead of the model's own")
    where.add_argument("--world", help="a world in its default config instead of the model's")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=12345)
    args = parser.parse_args()

    session = ort.InferenceSession(args.onnx, providers=["CPUExecutionProvider"])
    meta = session.get_modelmeta().custom_metadata_map
    if args.config or args.world:
        env = FlightschoolEnv(args.world, config=args.config, evaluation=True)
    else:
        env = FlightschoolEnv(config_text=meta["config"], evaluation=True)
    discrete = isinstance(env.action_space, spaces.Discrete)

    successes, (obs, _) = [], env.reset(seed=args.seed)
    while len(successes) < args.episodes:
        action = session.run(["action"], {"obs": obs[None]})[0][0]
        obs, _, terminated, truncated, info = env.step(int(action[0]) if discrete else action)
        if terminated or truncated:
            successes.append(info["success"])
            obs, _ = env.reset()
    print(f"{env.world} ({args.onnx}): success {100 * np.mean(successes):.1f}% over "
          f"{args.episodes} episodes")


if __name__ == "__main__":
    main()
