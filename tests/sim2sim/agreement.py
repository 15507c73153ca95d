#!/usr/bin/env python3
"""Agreement: the numpy quadrotor (quadrotor.py) against flightschool's rapier world.

For a few action sequences (a take-off from the ground; from rest in the air: roll, pitch and
yaw manoeuvres, seeded random sequences with motor lag, a heavier airframe with drag at 480 Hz,
an off-centre start, the thrust_fraction map, an expo on the rpm map, and [randomize]'s mass,
thrust, latency and wind against the same perturbations here), it runs
`flightschool rollout --env hover3d --set ... --actions FILE.json`, which prints every step's
observation, rebuilds the start state from the reset observation (position = target -
goal_error; level and at rest; `quad3d.hover.air_start_fraction = 1` for the air starts),
flies the same actions in quadrotor.py from the same config, builds the observation the same way
fly.py does, and requires every step's observation to agree with rapier's within the tolerances
below. It exits 1 when any case disagrees, 2 on bad input.

Usage: python3 tests/sim2sim/agreement.py [--bin target/release/flightschool] [--verbose]
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from fly import Observer  # noqa: E402
from quadrotor import ActionMap, Airframe, QuadBatch  # noqa: E402

ROOT = HERE.parent.parent

# Largest differences allowed over a case, per observation group, m, rotation-matrix entry, m/s,
# rad/s and action units. Rapier integrates semi-implicitly at physics_hz (first order in dt: its
# pose leads the exact one by about a*t*dt/2, and the difference halves when physics_hz
# doubles); quadrotor.py integrates by RK4 (here at dt/2). Measured worst cases over the ten
# air cases (3 s each, from rest in the air): position 5.4 mm and velocity 8.2 mm/s (thrust
# x0.8, the largest rotor speeds), rotation 2.7e-3 (the yaw spin), body rate 1.4 mrad/s; the
# action history 0 (the same numbers). Off the centre, rapier's f32 arithmetic adds a little:
# it puts each rotor's force at its world-frame point, and the lever arm (point - centre, about
# 3 cm) loses ulp(|position|) to cancellation, a spurious torque of order kf w^2 * 6e-8 m at
# 0.5 m (0.5 mrad/s over 3 s here). On the ground rapier's contact solver catches the 1 mm drop
# of the start with a small spin (1.7 mrad/s, down to 0.35 mrad/s at lift-off) that the plain
# floor of quadrotor.py does not have; over the 2 s take-off case: position 1.5 mm, rotation
# 5.2e-4, velocity 3.6 mm/s, body rate 1.7 mrad/s. The tolerances are 3-4x these; a wrong sign,
# lever arm, constant, frame, command map or perturbation shows as centimetres and tenths of a
# radian within these seconds.
TOLERANCE = {
    "air": {"position": 0.020, "rotation": 0.010, "velocity": 0.025, "angvel": 0.005,
            "action": 1e-6},
    "ground": {"position": 0.006, "rotation": 0.002, "velocity": 0.012, "angvel": 0.006,
               "action": 1e-6},
}


def names(history):
    """The hover3d observation names with `history` past actions."""
    out = [f"goal_error_{a}" for a in "xyz"] + [f"rotation_{i}" for i in range(9)]
    out += [f"velocity_{a}" for a in "xyz"] + [f"angular_velocity_body_{a}" for a in "xyz"]
    for k in range(1, history + 1):
        out += [f"action_t-{k}_{i}" for i in range(4)]
    return out


def toml_value(v):
    """A Python value as a TOML literal for --set."""
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(v)


def takeoff(steps):
    """Actions: 5 steps below hover thrust (held on the ground), a climb, a brake, then hover."""
    out = []
    for t in range(steps):
        c = -0.5 if t < 5 else 0.6 if t < 20 else -0.6 if t < 32 else 0.0
        out.append([c] * 4)
    return out


def manoeuvre(base, moves):
    """`base` with (start, signs, amplitude, length) moves added: +a, -2a, +a for `length` steps
    each, which turns the body and brings it back level and at rest."""
    out = [list(a) for a in base]
    for start, signs, amp, length in moves:
        for t in range(start, start + 3 * length):
            s = amp if t < start + length else -2 * amp if t < start + 2 * length else amp
            out[t] = [a + s * g for a, g in zip(out[t], signs)]
    return out


def seeded(base, seed, amp, start=5):
    """`base` plus a seeded, smooth random signal from `start` on: every 3 steps a new collective
    offset and per-rotor change of a random level (so the rates stay bounded)."""
    rng = np.random.default_rng(seed)
    out, level, held = [], np.zeros(4), np.zeros(4)
    for t, a in enumerate(base):
        if t >= start and t % 3 == 0:
            nxt = amp * rng.uniform(-1, 1, 4)
            held = 0.5 * amp * rng.uniform(-1, 1) + nxt - level
            level = nxt
        out.append(list(np.asarray(a) + (held if t >= start else 0.0)))
    return out


ROLL, PITCH, YAW = [1, -1, -1, 1], [-1, -1, 1, 1], [1, -1, 1, -1]
STEPS = 90
# A level drop and brake with commands where the expo's cubic term is half the map (a = ±0.7).
EXPO_CLIMB = [[-0.7] * 4] * 8 + [[0.7] * 4] * 9 + [[0.0] * 4] * 43
# Starts: on the ground at the origin, or in the air at rest (z in [0.25, 2] m) above it; one
# case starts off the centre (x, y in [-1, 1] m). At the origin rapier's f32 lever arms are
# exact (see TOLERANCE), so the other cases measure the dynamics alone.
GROUND = {"spawn_xy": 0.0, "air_start_fraction": 0.0}
AIR = {"spawn_xy": 0.0, "air_start_fraction": 1.0}
AIR_OFF_CENTRE = {"spawn_xy": 1.0, "air_start_fraction": 1.0}


def cases():
    """(name, quad3d overrides, quad3d.hover overrides, seed, actions, tolerance, [randomize]
    overrides, the model's perturbation)."""
    hover = [[0.0] * 4] * STEPS
    plain = [
        ("thrust_fraction map", TF, AIR, 6,
         manoeuvre(seeded([[hover_fraction(1.0)] * 4] * STEPS, 10, 0.01), [(50, ROLL, 0.02, 3)]),
         "air"),
        ("ground take-off", {}, GROUND, 0, takeoff(60), "ground"),
        ("roll, then pitch", {}, AIR, 1,
         manoeuvre(hover, [(5, ROLL, 0.1, 3), (40, PITCH, 0.1, 3)]), "air"),
        ("yaw spin up and down", {}, AIR, 2,
         manoeuvre(hover, [(5, YAW, 0.3, 10), (50, ROLL, 0.05, 4)]), "air"),
        ("seeded, motor lag 0.05 s", {"motor_tau": 0.05}, AIR, 3, seeded(hover, 7, 0.05), "air"),
        ("heavier, drag, 480 Hz, range 0.2",
         {"mass": 0.032, "drag": [0.01, 0.01, 0.02], "physics_hz": 480, "motor_range": 0.2,
          "motor_tau": 0.03}, AIR, 4,
         manoeuvre(seeded(hover, 8, 0.03), [(50, ROLL, 0.05, 4)]), "air"),
        ("off-centre start, seeded", {}, AIR_OFF_CENTRE, 5, seeded(hover, 9, 0.05), "air"),
        ("range 0.3 with an expo of 0.6: drop, brake, seeded",
         {"motor_range": 0.3, "motor_expo": 0.6}, AIR, 14, seeded(EXPO_CLIMB, 15, 0.01), "air"),
    ]
    return ([c + (None, None) for c in plain]
            + [(name, quad3d, AIR, seed, actions, "air", randomize, pert)
               for name, randomize, pert, quad3d, seed, actions in randomize_cases()])


# [randomize] cases: flightschool's perturbed true airframe and loop against the same
# perturbation here (name, [randomize] overrides, the model's perturbation, quad3d overrides,
# seed, actions). The command map keeps the nominal constants in both. The wind's heading is
# drawn from the episode's seed; the model takes it from rapier's first step (its size, 5% of
# the nominal weight, and its steadiness are what is checked).
def hover_fraction(weight_ratio):
    """The thrust_fraction action that carries `weight_ratio` x the nominal weight."""
    return 2.0 * weight_ratio / Airframe({}).thrust_to_weight - 1.0


TF = {"action_map": "thrust_fraction"}


def randomize_cases():
    """The [randomize] cases."""
    hover = [[0.0] * 4] * STEPS
    moves = manoeuvre(seeded(hover, 11, 0.05), [(40, ROLL, 0.1, 3)])
    # Mass and thrust fly the thrust_fraction map, which can carry them (the +-10% of
    # rpm_around_hover cannot carry 1/0.8 of the weight), at the collective that hovers. Its
    # action is a fraction of the top thrust: 0.01 is about 1% of the hover thrust, 0.1 under
    # rpm_around_hover about 2%, so these moves are as large as the other cases' (rapier's
    # first-order error grows with them, and halves with dt: 12 mm at 240 Hz, 6.5 mm at 480,
    # 3.6 mm at 960 for moves 2.5x larger).
    heavy = manoeuvre(seeded([[hover_fraction(1.2)] * 4] * STEPS, 12, 0.01),
                      [(40, ROLL, 0.02, 3)])
    weak = manoeuvre(seeded([[hover_fraction(1.0 / 0.8)] * 4] * STEPS, 13, 0.01),
                     [(40, PITCH, 0.02, 3)])
    return [
        ("randomize mass x1.2", {"mass": [1.2, 1.2]}, {"mass": 1.2}, TF, 7, heavy),
        ("randomize thrust x0.8", {"thrust": [0.8, 0.8]}, {"thrust": 0.8}, TF, 8, weak),
        ("randomize latency 1 step, lag 0.05 s", {"latency_steps": [1, 1]}, {"latency": 1},
         {"motor_tau": 0.05}, 9, moves),
        ("randomize wind 5% of weight", {"wind": [0.05, 0.05]}, {"wind": 0.05}, {}, 10,
         moves),
    ]


def rollout(binary, overrides, hover, seed, actions, workdir, randomize=None):
    """flightschool rollout's JSON for one hover3d world."""
    path = workdir / "actions.json"
    path.write_text(json.dumps(actions))
    cmd = [str(binary), "rollout", "--env", "hover3d", "--seed", str(seed), "--actions", str(path)]
    for k, v in overrides.items():
        cmd += ["--set", f"quad3d.{k}={toml_value(v)}"]
    for k, v in hover.items():
        cmd += ["--set", f"quad3d.hover.{k}={toml_value(v)}"]
    for k, v in (randomize or {}).items():
        cmd += ["--set", f"randomize.{k}={toml_value(v)}"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


def model_flight(overrides, reset_obs, actions, perturbation=None, rapier=None):
    """The model's observations (T, D) for the same config, start and actions, under
    `perturbation` (keys mass, thrust, latency, wind as in fly.py); the wind's heading is taken
    from `rapier`'s first observed velocity."""
    p = perturbation or {}
    air = Airframe({"quad3d": dict(overrides)}, "case")
    amap = ActionMap.from_airframe(air)
    observer = Observer(names(1), "case")
    start = air.target - np.asarray(reset_obs[:3], dtype=np.float64)
    wind = np.zeros(3)
    if p.get("wind"):
        heading = np.asarray(rapier[0][12:14], dtype=np.float64)
        wind[:2] = p["wind"] * air.weight * heading / np.linalg.norm(heading)
    sim = QuadBatch(air, [start], mass_scale=p.get("mass", 1.0),
                    thrust_scale=p.get("thrust", 1.0), wind=wind, rk4_per_physics_step=2)
    latency = int(p.get("latency", 0))
    chosen = np.zeros((1, latency + 1, 4))
    obs = []
    for a in actions:
        a = np.clip(np.asarray(a, dtype=np.float64), -1, 1)
        chosen = np.roll(chosen, 1, axis=1)
        chosen[:, 0] = a
        sim.step(amap.rpm(chosen[:, latency]))
        obs.append(observer.build(air.target, sim.p, sim.rotation(), sim.v, sim.w,
                                  chosen[:, :1])[0])
    return np.array(obs, dtype=np.float64), start


GROUPS = {"position": slice(0, 3), "rotation": slice(3, 12), "velocity": slice(12, 15),
          "angvel": slice(15, 18), "action": slice(18, 22)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", default=str(ROOT / "target" / "release" / "flightschool"))
    parser.add_argument("--verbose", action="store_true", help="print where each worst error is")
    args = parser.parse_args()
    if not pathlib.Path(args.bin).exists():
        print(f"error: --bin {args.bin}: no such file (build with cargo build --release)",
              file=sys.stderr)
        return 2
    failed = 0
    worst_all = {t: {g: 0.0 for g in GROUPS} for t in TOLERANCE}
    with tempfile.TemporaryDirectory(prefix="flightschool-agreement-") as tmp:
        for name, overrides, hover, seed, actions, tol, randomize, pert in cases():
            try:
                data = rollout(args.bin, overrides, hover, seed, actions, pathlib.Path(tmp),
                               randomize)
            except (RuntimeError, json.JSONDecodeError) as e:
                print(f"FAIL {name}: {e}")
                failed += 1
                continue
            rapier = np.array([s["obs"] for s in data["steps"]], dtype=np.float64)
            ended = [t for t, s in enumerate(data["steps"])
                     if s["terminated"][0] or s["truncated"][0]]
            if ended:
                print(f"FAIL {name}: the rapier episode ended at step {ended[0]} "
                      f"({data['steps'][ended[0]]['outcome'][0]}); shorten the sequence")
                failed += 1
                continue
            model, start = model_flight(overrides, data["reset_obs"], actions, pert, rapier)
            z = start[2] + float(data["reset_obs"][2]) - rapier[:, 2]
            if tol == "air" and z.min() < 0.1:
                print(f"FAIL {name}: rapier's drone came down to z = {z.min():.2f} m in an air "
                      "case; change the sequence")
                failed += 1
                continue
            errs = {g: np.abs(model[:, s] - rapier[:, s]).max(axis=1) for g, s in GROUPS.items()}
            worst = {g: float(e.max()) for g, e in errs.items()}
            ok = all(worst[g] <= TOLERANCE[tol][g] for g in GROUPS)
            failed += not ok
            print(f"{'ok  ' if ok else 'FAIL'} {name:<36} start ({start[0]:+.2f}, "
                  f"{start[1]:+.2f}, {start[2]:.3f}), z {z.min():.2f}..{z.max():.2f} m: "
                  f"max |d goal_error| {worst['position'] * 1e3:.2f} mm, "
                  f"|d rotation| {worst['rotation']:.1e}, "
                  f"|d velocity| {worst['velocity'] * 1e3:.2f} mm/s, "
                  f"|d body rate| {worst['angvel'] * 1e3:.2f} mrad/s, "
                  f"|d action| {worst['action']:.0e}")
            if args.verbose:
                for g, e in errs.items():
                    print(f"       {g:<9} worst at step {int(e.argmax())}")
            for g in GROUPS:
                worst_all[tol][g] = max(worst_all[tol][g], worst[g])
    for t, w in worst_all.items():
        print(f"worst, {t} cases: " + ", ".join(f"{g} {v:.2e}" for g, v in w.items())
              + " (tolerances " + ", ".join(f"{v:g}" for v in TOLERANCE[t].values()) + ")")
    print(f"agreement: {len(cases()) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
