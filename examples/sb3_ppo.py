"""Stable-Baselines3 PPO on flightschool's Rust vectorised worlds, then a held-out evaluation.

    pip install -r python/requirements-sb3.txt ./python      # SB3 and torch, then flightschool
    python examples/sb3_ppo.py --world landing2d --steps 300000

Trains through `flightschool.sb3.FlightschoolVecEnv` (8 worlds stepped in one call into Rust,
wrapped in SB3's `VecMonitor` for the episode statistics SB3 logs), then flies the
deterministic policy in evaluation worlds (training-only curricula off, other seeds) and
prints the success rate the worlds judge (`info["success"]` at each episode's end).
"""

import argparse

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from flightschool.sb3 import FlightschoolVecEnv


def evaluate(model, world, episodes, seed):
    """Success rate and mean return of the deterministic policy over `episodes` episodes."""
    envs = FlightschoolVecEnv(world, 8, seed=seed, evaluation=True)
    obs, returns, running, results = envs.reset(), [], np.zeros(envs.num_envs), []
    while len(results) < episodes:
        action, _ = model.predict(obs, deterministic=True)
        obs, rewards, dones, infos = envs.step(action)
        running += rewards
        for i in np.flatnonzero(dones):
            results.append(infos[i]["success"])
            returns.append(running[i])
            running[i] = 0.0
    return float(np.mean(results[:episodes])), float(np.mean(returns[:episodes]))


def main():
    parser = argparse.ArgumentParser(description="SB3 PPO on a flightschool world")
    parser.add_argument("--world", default="landing2d")
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--save", help="where to save the SB3 model (.zip)")
    args = parser.parse_args()
    torch.set_num_threads(1)  # a 64×64 MLP: one thread is fastest
    envs = VecMonitor(FlightschoolVecEnv(args.world, 8, seed=args.seed))
    model = PPO("MlpPolicy", envs, n_steps=256, batch_size=512, n_epochs=10, ent_coef=0.01,
                seed=args.seed, device="cpu", verbose=1)
    model.learn(total_timesteps=args.steps)
    if args.save:
        model.save(args.save)
    success, ret = evaluate(model, args.world, args.episodes, seed=10_000 + args.seed)
    print(f"{args.world}: {args.steps} steps; held-out success {100 * success:.0f}% "
          f"over {args.episodes} episodes, mean return {ret:.1f}")


if __name__ == "__main__":
    main()
