"""Stable-Baselines3 PPO through `flightschool.sb3.FlightschoolVecEnv` (the Rust vectorised
worlds) against SB3's `DummyVecEnv` over the same number of `flightschool.make` environments,
in one process, one torch thread, the same hyperparameters; and how much of the adapter's
training time its env side takes (reset, step_async and step_wait, timed inside the process).

    pip install -r python/requirements-sb3.txt ./python
    python python/benches/sb3_vec.py [--worlds landing2d,hover3d] [--steps 65536] [--repeats 3]
                                     [--threads 1]

Prints, per world and way, env steps per wall second and per CPU second of `PPO.learn`, the
env side's share of it, and for the adapter the share inside the one Rust call per step.
Runs alternate (adapter, DummyVecEnv, adapter, ...), so load on the machine hits both alike.
`--threads` steps the adapter's worlds on that many threads (torch keeps one).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import flightschool
from flightschool.sb3 import FlightschoolVecEnv

NUM_ENVS = 8
PPO_ARGS = dict(n_steps=256, batch_size=512, n_epochs=10, learning_rate=3e-4, seed=0,
                device="cpu", verbose=0)


class _Timer:
    """Seconds spent in the wrapped callables, summed."""

    def __init__(self):
        self.total = 0.0

    def wrap(self, fn):
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - t

        return timed


class _TimedWorlds:
    """The adapter's Rust `VecWorld`, its `step_ends` calls timed."""

    def __init__(self, vec, timer: _Timer):
        self._vec, self.step_ends = vec, timer.wrap(vec.step_ends)

    def __getattr__(self, name):
        return getattr(self._vec, name)


def run(world: str, way: str, steps: int, threads: int) -> dict:
    """Trains PPO for `steps` env steps on `NUM_ENVS` worlds one way; returns its figures."""
    if way == "adapter":
        envs = FlightschoolVecEnv(world, NUM_ENVS, seed=1, threads=threads)
    else:
        envs = DummyVecEnv([lambda: flightschool.make(world)] * NUM_ENVS)
        envs.seed(1)
    env_side, rust = _Timer(), _Timer()
    for name in ("reset", "step_async", "step_wait"):
        setattr(envs, name, env_side.wrap(getattr(envs, name)))
    if way == "adapter":
        envs._vec = _TimedWorlds(envs._vec, rust)
    model = PPO("MlpPolicy", envs, **PPO_ARGS)
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    done = model.num_timesteps
    return dict(world=world, way=way, steps=done, wall=wall, rate=done / wall, cpu_rate=done / cpu,
                env=env_side.total / wall, rust=rust.total / wall if way == "adapter" else None)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", default="landing2d,hover3d")
    parser.add_argument("--steps", type=int, default=65536, help="env steps per training run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="threads the adapter steps on")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"PPO {PPO_ARGS}, {NUM_ENVS} worlds, torch threads {torch.get_num_threads()}, "
          f"adapter threads {args.threads}")
    print(f"{'world':<10} {'way':<12} {'steps':>6} {'wall s':>7} {'steps/s':>8} "
          f"{'steps/CPU s':>11} {'env s':>6} {'env side':>8} {'in Rust':>7}")
    results = []
    for world in args.worlds.split(","):
        for _ in range(args.repeats):
            for way in ("adapter", "dummy"):
                r = run(world, way, args.steps, args.threads)
                results.append(r)
                rust = f"{100 * r['rust']:6.1f}%" if r["rust"] is not None else f"{'':>7}"
                print(f"{r['world']:<10} {'adapter' if way == 'adapter' else 'DummyVecEnv':<12} "
                      f"{r['steps']:>6} {r['wall']:>7.2f} {r['rate']:>8.0f} {r['cpu_rate']:>11.0f} "
                      f"{r['env'] * r['wall']:>6.2f} {100 * r['env']:>7.1f}% {rust}", flush=True)
    print("\nmedian of the repeats:")
    for world in args.worlds.split(","):
        med = {w: {k: statistics.median(r[k] for r in results
                                        if r["world"] == world and r["way"] == w)
                   for k in ("rate", "cpu_rate", "env")} for w in ("adapter", "dummy")}
        a, d = med["adapter"], med["dummy"]
        print(f"  {world}: adapter {a['rate']:.0f} steps/s ({a['cpu_rate']:.0f}/CPU s), "
              f"DummyVecEnv {d['rate']:.0f} ({d['cpu_rate']:.0f}/CPU s): "
              f"{a['rate'] / d['rate']:.2f}x; env side {100 * a['env']:.1f}% (adapter), "
              f"{100 * d['env']:.1f}% (DummyVecEnv)")


if __name__ == "__main__":
    main()
