#!/usr/bin/env python3
"""Env steps per second from Python: flightschool's worlds (one `gymnasium.Env`, and the
vectorised env) against Gymnasium's LunarLander (one env, and `SyncVectorEnv`).

Actions are drawn up front (uniformly from the action space), so the figures time `step` (and
the resets an episode end needs), not the sampling. Prints a Markdown table: wall-clock steps/s
and steps per CPU-second.

Usage: python python/benches/throughput.py [--steps 100000]
LunarLander needs `pip install "gymnasium[box2d]"`; it is skipped when that is missing.
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import flightschool


def actions_for(space, steps, seed=0):
    space.seed(seed)
    return [space.sample() for _ in range(min(steps, 4096))]


def time_env(env, steps):
    acts = actions_for(env.action_space, steps)
    env.reset(seed=0)
    t, c = time.perf_counter(), time.process_time()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(acts[i % len(acts)])
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t), steps / (time.process_time() - c)


def time_vec(envs, steps):
    calls = max(1, steps // envs.num_envs)
    acts = actions_for(envs.action_space, calls)
    envs.reset(seed=0)
    t, c = time.perf_counter(), time.process_time()
    for i in range(calls):
        envs.step(acts[i % len(acts)])
    n = calls * envs.num_envs
    return n / (time.perf_counter() - t), n / (time.process_time() - c)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    rows = []
    for world in ["landing2d", "hover3d"]:
        rows.append((f"flightschool {world}, gymnasium.Env", time_env(flightschool.make(world), args.steps)))
        for n in (8, 64):
            rows.append((f"flightschool {world}, VectorEnv × {n}",
                         time_vec(flightschool.make(world, num_envs=n), args.steps)))
    try:
        lunar = gym.make("LunarLander-v3")
    except Exception as e:  # box2d missing
        print(f"LunarLander skipped: {e}")
    else:
        rows.append(("gymnasium LunarLander-v3, gymnasium.Env", time_env(lunar, args.steps)))
        sync = gym.make_vec("LunarLander-v3", num_envs=8, vectorization_mode="sync")
        rows.append(("gymnasium LunarLander-v3, SyncVectorEnv × 8", time_vec(sync, args.steps)))
    print("| env | env steps/s | env steps per CPU-second |")
    print("|---|---:|---:|")
    for name, (wall, cpu) in rows:
        print(f"| {name} | {wall:,.0f} | {cpu:,.0f} |")


if __name__ == "__main__":
    main()
