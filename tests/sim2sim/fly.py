#!/usr/bin/env python3
"""Sim-to-sim transfer: fly an exported hover3d policy (ONNX) in an independent simulator.

The policy is run with onnxruntime, the dynamics by quadrotor.py (numpy RK4 Newton-Euler, no
rapier). Everything the flight needs is read from the ONNX model's metadata: the airframe and
the task from `config` (the resolved TOML), the observation layout from `observation`, and the
command map from `action_map`. The hover task: start at rest on the ground at x, y ~ U[-1, 1] m,
level; reach `[quad3d.hover].target`; `duration_s` long; success = within `success_radius` of
the target for the last `success_hold_s`; lost = tilt > `max_tilt_deg` or out of the bounds.

It flies every condition (one perturbation of the true airframe or of the loop around it; the
command map keeps the nominal constants; the motors respond at once unless a condition sets
`tau`, whatever the config's `motor_tau`, as `flightschool robustness` does), all episodes of all conditions batched through one
onnxruntime call per control step, prints a table and optionally writes JSON. It exits 1 when
any condition's success rate is below --min-success, 2 on bad input.

Usage:
  python tests/sim2sim/fly.py --onnx policy.onnx [--episodes 100] [--seed 0] [--json out.json]
      [--conditions nominal,mass0.8,...] [--min-success 0.95 [--judge nominal,...]] [--pid]
  python tests/sim2sim/fly.py --pid [--checkpoint run/final.safetensors]
      # the PID alone, on the default airframe or the checkpoint's

The observation's action history holds the policy's own clamped actions, newest first (zeros
at reset); under latency the newest ones have not reached the rotors yet.

Conditions are names from the table below, or custom ones written as `key=value` pairs joined by
`+` (keys: mass, thrust, latency, tau, pos_noise, vel_noise, rate_noise, wind), e.g.
`mass=1.1+latency=2`.
"""

import argparse
import json
import math
import pathlib
import re
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from quadrotor import (  # noqa: E402
    ActionMap, Airframe, ModelError, QuadBatch, checkpoint_facts, load_onnx_metadata,
    load_safetensors_metadata)

# Sensor noise of the `noise` condition: position (m), velocity (m/s), body rate (rad/s).
NOISE = {"pos_noise": 0.005, "vel_noise": 0.01, "rate_noise": 0.05}

# name -> perturbation (keys as in custom conditions; missing keys are nominal).
CONDITIONS = {
    "nominal": {},
    "mass0.8": {"mass": 0.8},
    "mass1.2": {"mass": 1.2},
    "thrust0.8": {"thrust": 0.8},
    "thrust1.2": {"thrust": 1.2},
    "latency1": {"latency": 1},
    "lag0.05": {"tau": 0.05},
    "noise": dict(NOISE),
    "wind0.05": {"wind": 0.05},
    "combined": {"mass": 1.1, "thrust": 0.9, "latency": 1, "tau": 0.05, **NOISE, "wind": 0.05},
}
KEYS = {"mass": float, "thrust": float, "latency": int, "tau": float, "pos_noise": float,
        "vel_noise": float, "rate_noise": float, "wind": float}


def describe(p):
    """A short description of perturbation `p`."""
    if not p:
        return "nominal airframe"
    parts = []
    if "mass" in p:
        parts.append(f"mass x{p['mass']:g}")
    if "thrust" in p:
        parts.append(f"kf x{p['thrust']:g}")
    if p.get("latency"):
        parts.append(f"latency {p['latency']} step" + ("s" if p["latency"] > 1 else ""))
    if "tau" in p:
        parts.append(f"motor tau {p['tau']:g} s")
    if any(k in p for k in NOISE):
        parts.append("noise {:g} m/{:g} m/s/{:g} rad/s".format(
            *(p.get(k, 0.0) for k in NOISE)))
    if "wind" in p:
        parts.append(f"wind {p['wind']:g} W")
    return ", ".join(parts)


def parse_conditions(text):
    """[(name, perturbation)] from a comma-separated list; raises ModelError naming the bad one."""
    out = []
    for item in [s.strip() for s in text.split(",") if s.strip()]:
        if item in CONDITIONS:
            out.append((item, CONDITIONS[item]))
            continue
        if "=" not in item:
            raise ModelError(f"--conditions: unknown condition {item!r} (known: "
                             f"{', '.join(CONDITIONS)}, or key=value+... with keys "
                             f"{', '.join(KEYS)})")
        p = {}
        for pair in item.split("+"):
            key, _, value = pair.partition("=")
            if key not in KEYS:
                raise ModelError(f"--conditions: {item!r}: unknown key {key!r} (expected one of "
                                 f"{', '.join(KEYS)})")
            try:
                p[key] = KEYS[key](value)
            except ValueError:
                raise ModelError(f"--conditions: {item!r}: {key} expects a "
                                 f"{KEYS[key].__name__}, got {value!r}") from None
            if p[key] < 0:
                raise ModelError(f"--conditions: {item!r}: {key} must not be negative")
        out.append((item, p))
    if not out:
        raise ModelError("--conditions: expected at least one condition")
    return out


class Observer:
    """Builds observations from the names of the checkpoint's `observation` metadata."""

    PATTERNS = [
        (re.compile(r"goal_error_([xyz])$"), "goal_error"),
        (re.compile(r"goal_error_integral_([xyz])$"), "integral"),
        (re.compile(r"rotation_([0-8])$"), "rotation"),
        (re.compile(r"velocity_([xyz])$"), "velocity"),
        (re.compile(r"angular_velocity_body_([xyz])$"), "angvel"),
        (re.compile(r"action_t-([0-9]+)_([0-3])$"), "action"),
    ]

    def __init__(self, names, where, integral_tau=0.0, control_dt=1.0 / 30.0):
        self.fields = []
        self.history = 0
        # The goal error's leaky integral (quad3d.error_integral_s): each reading adds e*dt to
        # exp(-dt/tau) of the last.
        self.tau, self.dt = integral_tau, control_dt
        self.integral = None
        for i, name in enumerate(names):
            for pat, kind in self.PATTERNS:
                m = pat.match(name)
                if m:
                    if kind == "action":
                        k, r = int(m.group(1)), int(m.group(2))
                        if k < 1:
                            raise ModelError(f"{where}: observation {i} {name!r}: K starts at 1")
                        self.history = max(self.history, k)
                        self.fields.append((kind, (k - 1, r)))
                    elif kind == "rotation":
                        j = int(m.group(1))
                        self.fields.append((kind, (j // 3, j % 3)))
                    else:
                        self.fields.append((kind, "xyz".index(m.group(1))))
                    break
            else:
                raise ModelError(f"{where}: observation {i} is {name!r}, which a hover3d flight "
                                 "does not provide (expected goal_error_*, rotation_0..8, "
                                 "velocity_*, angular_velocity_body_*, action_t-K_I, "
                                 "goal_error_integral_*)")
        if any(kind == "integral" for kind, _ in self.fields) and self.tau <= 0.0:
            raise ModelError(f"{where}: the observation has goal_error_integral_* but "
                             "quad3d.error_integral_s is not > 0")

    def reset(self, n):
        """A new batch of episodes: the integral starts from nothing."""
        self.integral = np.zeros((n, 3))

    def build(self, target, pos, rot, vel, angvel, history):
        """Observations (N, D) float32; `history` (N, H, 4) newest first."""
        n = len(pos)
        obs = np.empty((n, len(self.fields)), dtype=np.float32)
        err = target[None, :] - pos
        if self.tau > 0.0:
            if self.integral is None or len(self.integral) != n:
                self.reset(n)
            self.integral = math.exp(-self.dt / self.tau) * self.integral + self.dt * err
        for j, (kind, ix) in enumerate(self.fields):
            if kind == "goal_error":
                obs[:, j] = err[:, ix]
            elif kind == "integral":
                obs[:, j] = self.integral[:, ix]
            elif kind == "rotation":
                obs[:, j] = rot[:, ix[0], ix[1]]
            elif kind == "velocity":
                obs[:, j] = vel[:, ix]
            elif kind == "angvel":
                obs[:, j] = angvel[:, ix]
            else:
                obs[:, j] = history[:, ix[0], ix[1]]
        return obs


class OnnxPolicy:
    """The exported policy's deterministic action (the clamped Gaussian mean)."""

    def __init__(self, sess):
        self.sess = sess
        outputs = [o.name for o in sess.get_outputs()]
        if "action" not in outputs:
            raise ModelError(f"the ONNX model has no 'action' output (outputs: {outputs})")
        self.input = sess.get_inputs()[0].name

    def reset(self, n):
        pass

    def __call__(self, obs):
        return self.sess.run(["action"], {self.input: obs})[0]


class PidPolicy:
    """A cascaded controller on the same (noisy) observation: position PD with an integral on
    every axis (the altitude one carries a mass or thrust error, the horizontal ones a wind;
    integrated only within I_ZONE m and V_ZONE m/s, so the climb does not wind it up), a thrust
    vector limited to 30 degrees of tilt, a geometric attitude controller on SO(3) (Lee, Leok and
    McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)") with yaw held at 0,
    and the exact rotor mix. It knows only the nominal airframe. The gains were tuned in this
    simulator for the Crazyflie under one step of latency plus a 0.05 s motor lag together (a
    stiffer attitude loop, KR = 100, loses that case); with the thrust_fraction map it holds
    99-100% in every condition of fly.py, with rpm_around_hover's +-10% it lacks the authority
    for +-20% of mass or thrust."""

    KP, KD, KI, I_ZONE, V_ZONE = 4.0, 3.2, 3.0, 1.0, 0.3
    KR, KW = 50.0, 12.0
    MAX_TILT = math.radians(30.0)

    def __init__(self, air, amap, control_dt):
        self.air, self.amap, self.dt = air, amap, control_dt
        kf, km, d = air.kf, air.km, air.arm / math.sqrt(2.0)
        c = km / kf
        mix = np.array([[1, 1, 1, 1], [d, -d, -d, d], [-d, -d, d, d], [c, -c, c, -c]])
        self.unmix = np.linalg.inv(mix)
        self.observer = None

    def reset(self, n):
        self.integral = np.zeros((n, 3))

    def __call__(self, obs):
        o = self.observer
        cols = {f: j for j, f in enumerate(o.fields)}
        get = lambda kind, ix: obs[:, cols[(kind, ix)]].astype(np.float64)  # noqa: E731
        e = np.stack([get("goal_error", i) for i in range(3)], 1)
        v = np.stack([get("velocity", i) for i in range(3)], 1)
        w = np.stack([get("angvel", i) for i in range(3)], 1)
        r = np.stack([np.stack([get("rotation", (a, b)) for b in range(3)], 1)
                      for a in range(3)], 1)
        # Conditional integration (only within I_ZONE of the target and below V_ZONE, so the
        # climb does not wind it up), bounded to 0.3 g of correction.
        near = (np.abs(e) < self.I_ZONE) & (np.abs(v) < self.V_ZONE)
        bound = 0.3 * self.air.gravity / self.KI
        self.integral = np.clip(self.integral + np.where(near, e, 0.0) * self.dt, -bound, bound)
        air = self.air
        acc = self.KP * e - self.KD * v + self.KI * self.integral
        acc[:, 2] += air.gravity
        acc[:, 2] = np.maximum(acc[:, 2], 0.2 * air.gravity)
        horiz = np.linalg.norm(acc[:, :2], axis=1)
        limit = acc[:, 2] * math.tan(self.MAX_TILT)
        acc[:, :2] *= np.minimum(1.0, limit / np.maximum(horiz, 1e-9))[:, None]
        force = air.mass * acc
        zd = force / np.linalg.norm(force, axis=1, keepdims=True)
        yd = np.cross(zd, np.array([1.0, 0.0, 0.0]))
        yd /= np.linalg.norm(yd, axis=1, keepdims=True)
        xd = np.cross(yd, zd)
        rd = np.stack([xd, yd, zd], axis=2)
        thrust = np.einsum("ni,ni->n", force, r[:, :, 2])
        m = np.einsum("nji,njk->nik", rd, r) - np.einsum("nji,njk->nik", r, rd)
        e_r = 0.5 * np.stack([m[:, 2, 1], m[:, 0, 2], m[:, 1, 0]], 1)
        torque = air.inertia[None, :] * (-self.KR * e_r - self.KW * w)
        f = np.concatenate([thrust[:, None], torque], 1) @ self.unmix.T
        rpm = np.sqrt(np.maximum(f, 0.0) / air.kf)
        return self.amap.action(rpm).astype(np.float32)


def fly(policy, air, amap, observer, conditions, episodes, seed, rk4=1):
    """Flies `episodes` hover episodes under each condition; returns one result dict each."""
    c = len(conditions)
    n = episodes * c
    spawn_rng = np.random.default_rng(seed)
    xy = spawn_rng.uniform(-air.spawn_xy, air.spawn_xy, size=(episodes, 2))
    pos = np.zeros((episodes, 3))
    pos[:, :2] = xy
    pos[:, 2] = air.rest_height + 1e-3
    pos = np.tile(pos, (c, 1))
    col = lambda key, default: np.repeat(  # noqa: E731
        [float(p.get(key, default)) for _, p in conditions], episodes)
    mass, thrust, tau = col("mass", 1.0), col("thrust", 1.0), col("tau", 0.0)
    latency = col("latency", 0).astype(int)
    sigma = np.stack([col(k, 0.0) for k in NOISE], 1)
    wind_rng = np.random.default_rng([seed, 2])
    angle = wind_rng.uniform(0.0, 2.0 * math.pi, size=n)
    wind = col("wind", 0.0)[:, None] * air.weight * np.stack(
        [np.cos(angle), np.sin(angle), np.zeros(n)], 1)
    noise_rng = np.random.default_rng([seed, 1])
    sim = QuadBatch(air, pos, mass_scale=mass, thrust_scale=thrust, tau=tau, wind=wind,
                    rk4_per_physics_step=rk4)
    depth = max(observer.history, int(latency.max()) + 1, 1)
    chosen = np.zeros((n, depth, 4))
    policy.reset(n)
    observer.reset(n)
    steps, hold = air.episode_steps, air.hold_steps
    active = np.ones(n, dtype=bool)
    within = np.zeros(n, dtype=int)
    outcome = np.array(["timeout"] * n, dtype=object)
    final = np.zeros(n)
    rows = np.arange(n)

    def observe():
        noise = noise_rng.standard_normal((n, 9)) * np.repeat(sigma, 3, axis=1)
        return observer.build(air.target, sim.p + noise[:, 0:3], sim.rotation(),
                              sim.v + noise[:, 3:6], sim.w + noise[:, 6:9],
                              chosen[:, :observer.history])

    obs = observe()
    for t in range(steps):
        a = np.clip(np.asarray(policy(obs), dtype=np.float64), -1.0, 1.0)
        chosen = np.roll(chosen, 1, axis=1)
        chosen[:, 0] = a
        applied = chosen[rows, latency]
        sim.step(amap.rpm(applied), active)
        dist = np.linalg.norm(air.target[None, :] - sim.p, axis=1)
        out = ((sim.p < air.bounds_min).any(1) | (sim.p > air.bounds_max).any(1))
        crashed = sim.tilt() > math.radians(air.max_tilt_deg)
        ended = active & (out | crashed)
        outcome[ended & out] = "out_of_bounds"
        outcome[ended & ~out] = "crashed"
        final[active] = dist[active]
        within = np.where(dist <= air.success_radius, within + 1, 0)
        active &= ~ended
        if t + 1 == steps:
            outcome[active & (within >= hold)] = "reached"
        obs = observe()
    results = []
    for i, (name, p) in enumerate(conditions):
        s = slice(i * episodes, (i + 1) * episodes)
        o = outcome[s]
        results.append({
            "condition": name,
            "description": describe(p),
            "perturbation": p,
            "episodes": episodes,
            "success": float(np.mean(o == "reached")),
            "median_final_distance_m": float(np.median(final[s])),
            "crash": float(np.mean((o == "crashed") | (o == "out_of_bounds"))),
            "timeout": float(np.mean(o == "timeout")),
        })
    return results


def table(label, results):
    """The results as printed rows."""
    w = max([12] + [len(r["condition"]) for r in results])
    lines = [f"{label}",
             f"  {'condition':<{w}} {'success':>8} {'median final':>13} {'crash':>7} "
             f"{'timeout':>8}  perturbation"]
    for r in results:
        lines.append(f"  {r['condition']:<{w}} {100 * r['success']:>7.0f}% "
                     f"{100 * r['median_final_distance_m']:>10.1f} cm "
                     f"{100 * r['crash']:>6.0f}% {100 * r['timeout']:>7.0f}%  {r['description']}")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", help="the exported policy (flightschool export --onnx)")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per condition")
    parser.add_argument("--seed", type=int, default=0, help="seed of spawns, wind and noise")
    parser.add_argument("--conditions", default=",".join(CONDITIONS),
                        help="comma-separated condition names or key=value+... (default: all)")
    parser.add_argument("--min-success", type=float,
                        help="exit 1 when any condition's success rate is below this (0..1)")
    parser.add_argument("--judge",
                        help="comma-separated conditions --min-success applies to (default: all)")
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("--pid", action="store_true",
                        help="also fly the built-in PID (alone without --onnx)")
    parser.add_argument("--checkpoint",
                        help="without --onnx: a .safetensors checkpoint whose embedded config "
                             "(airframe, task, command map) the PID flies")
    parser.add_argument("--pid-map", choices=["rpm_around_hover", "thrust_fraction"],
                        help="the PID's command map (default: the policy's, or the config's)")
    parser.add_argument("--rk4-substeps", type=int, default=1,
                        help="RK4 steps per physics step (default 1: RK4 at physics_hz)")
    args = parser.parse_args(argv)
    try:
        if args.episodes < 1:
            raise ModelError(f"--episodes: expected at least 1, got {args.episodes}")
        if args.rk4_substeps < 1:
            raise ModelError(f"--rk4-substeps: expected at least 1, got {args.rk4_substeps}")
        if args.min_success is not None and not 0.0 <= args.min_success <= 1.0:
            raise ModelError(f"--min-success: expected a number in [0, 1], got "
                             f"{args.min_success}")
        if not args.onnx and not args.pid:
            raise ModelError("expected --onnx FILE, --pid, or both")
        if args.checkpoint and args.onnx:
            raise ModelError("--checkpoint: only without --onnx (the ONNX model carries the "
                             "config)")
        conditions = parse_conditions(args.conditions)
        judge = {c for c, _ in conditions}
        if args.judge is not None:
            judge = {j.strip() for j in args.judge.split(",") if j.strip()}
            unknown = judge - {c for c, _ in conditions}
            if unknown:
                raise ModelError(f"--judge: {', '.join(sorted(unknown))} not among --conditions")
        flights = []
        if args.onnx:
            meta, sess = load_onnx_metadata(args.onnx)
            air, amap, names = checkpoint_facts(meta, args.onnx)
            observer = Observer(names, args.onnx, air.error_integral_s, 1.0 / air.control_hz)
            inputs = sess.get_inputs()[0].shape
            if len(inputs) != 2 or inputs[1] != len(names):
                raise ModelError(f"{args.onnx}: input shape {inputs} does not match the "
                                 f"{len(names)} observation names")
            flights.append((f"policy {args.onnx}", OnnxPolicy(sess), observer, amap))
        elif args.checkpoint:
            meta = load_safetensors_metadata(args.checkpoint)
            air, amap, _ = checkpoint_facts(meta, args.checkpoint)
        else:
            air = Airframe({}, "defaults")
            amap = ActionMap.from_airframe(air)
        if args.pid:
            pid_names = (["goal_error_x", "goal_error_y", "goal_error_z"]
                         + [f"rotation_{i}" for i in range(9)]
                         + ["velocity_x", "velocity_y", "velocity_z"]
                         + [f"angular_velocity_body_{a}" for a in "xyz"])
            pid_map = amap
            if args.pid_map:
                pid_map = ActionMap({"kind": args.pid_map, "hover_rpm": air.hover_rpm,
                                     "max_rpm": air.max_rpm, "range": air.motor_range})
            pid = PidPolicy(air, pid_map, 1.0 / air.control_hz)
            pid.observer = Observer(pid_names, "pid")
            flights.append((f"PID (built in, {pid_map.kind})", pid, pid.observer, pid_map))
    except ModelError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    report = {"onnx": args.onnx, "episodes": args.episodes, "seed": args.seed,
              "airframe": {"mass": air.mass, "kf": air.kf, "physics_hz": air.physics_hz,
                           "control_hz": air.control_hz, "action_map": amap.kind},
              "flights": []}
    failed = []
    for label, policy, obs, flight_map in flights:
        start = time.time()
        results = fly(policy, air, flight_map, obs, conditions, args.episodes, args.seed,
                      args.rk4_substeps)
        print(table(f"{label}: {args.episodes} episodes per condition, seed {args.seed} "
                    f"({time.time() - start:.1f} s)", results))
        report["flights"].append({"label": label, "results": results})
        judged = label.startswith("policy") or not args.onnx
        if args.min_success is not None and judged:
            failed += [f"{label}: {r['condition']} {100 * r['success']:.0f}%" for r in results
                       if r["condition"] in judge and r["success"] < args.min_success]
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")
    if failed:
        print(f"below --min-success {args.min_success:g}: " + "; ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
