"""An independent quadrotor simulator in numpy, vectorised over N episodes at once.

It integrates the Newton-Euler equations of a rigid body (position, world-frame velocity, a unit
quaternion body->world renormalised every step, and the body-frame Euler equation
I w' = tau - w x (I w) with a diagonal inertia) by classical fourth-order Runge-Kutta at the
physics rate (or a multiple of it), with the rotor commands held over each control step. It shares
no code with flightschool's rapier worlds: only the constants, read from a checkpoint's embedded
config (the resolved TOML), and the documented conventions:

- body frame x forward, y left, z up; world z up, gravity -z;
- X layout, rotors on the diagonals at arm/sqrt(2): 0 front-left (+,+), 1 front-right (+,-),
  2 back-right (-,-), 3 back-left (-,+); rotors 0 and 2 spin clockwise seen from above and
  twist the body by +km w^2 about body z, rotors 1 and 3 by -km w^2;
- each rotor pushes kf w^2 along body z at its position; optional linear body drag;
- first-order motor lag per physics step: w += (1 - exp(-dt/tau)) (cmd - w); rotors start at
  the nominal hover speed.

Perturbations act on the TRUE airframe only (the command map keeps the nominal constants, as
a flight controller would): mass scale (mass only; the inertia stays nominal), thrust-constant
scale (kf only), motor time constant, and a steady horizontal force (wind) given in newtons per
episode. Sensor noise and action latency belong to the loop around the simulator (fly.py).

The ground is a floor at z = body half height: the body cannot sink below it, and while it
touches it with less upward thrust than its weight it is held at rest and level (friction holds
it against the wind). This is much simpler than rapier's contact solver (a box with friction and
a little penetration, whose catch of the 1 mm drop at the start leaves a small spin), and is
only meant for take-off from rest and for a crashed drone lying still; over the 2 s take-off of
agreement.py it stays within 1.5 mm and 3.6 mm/s of rapier.
"""

import json
import math
import sys

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - older Pythons
    try:
        import tomli as tomllib
    except ModuleNotFoundError:
        tomllib = None

# The defaults of flightschool's `[quad3d]` (src/config/quad3d.rs), used for keys a config
# leaves out (a checkpoint's embedded config is resolved and has them all).
QUAD3D_DEFAULTS = {
    "mass": 0.027,
    "arm": 0.0397,
    "inertia": [1.4e-5, 1.4e-5, 2.17e-5],
    "kf": 3.16e-10,
    "km": 7.94e-12,
    "thrust_to_weight": 2.25,
    "gravity": 9.8,
    "physics_hz": 240,
    "control_hz": 30,
    "action_map": "rpm_around_hover",
    "motor_range": 0.1,
    "motor_expo": 0.0,
    "action_history": 1,
    "motor_tau": 0.0,
    "error_integral_s": 0.0,
    "drag": [0.0, 0.0, 0.0],
    "body_half": [0.045, 0.045, 0.015],
    "success_radius": 0.1,
    "success_hold_s": 1.0,
    "max_tilt_deg": 60.0,
}
HOVER_DEFAULTS = {
    "target": [0.0, 0.0, 1.0],
    "spawn_xy": 1.0,
    "duration_s": 5.0,
    "bounds_min": [-2.5, -2.5, -0.5],
    "bounds_max": [2.5, 2.5, 3.0],
}
ROTOR_ORDER = ["front_left", "front_right", "back_right", "back_left"]
SPIN = ["cw", "ccw", "cw", "ccw"]
YAW_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])


class ModelError(Exception):
    """A checkpoint or config this simulator cannot fly (the message names the key)."""


def parse_toml(text, where):
    """The TOML `text` as a dict; `where` names it in errors."""
    if tomllib is None:
        raise ModelError(f"{where}: reading TOML needs Python >= 3.11 or the tomli package")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelError(f"{where}: not valid TOML: {e}") from e


class Airframe:
    """The nominal constants of `[quad3d]` and `[quad3d.hover]` of a config dict."""

    def __init__(self, config, where="config"):
        q = dict(QUAD3D_DEFAULTS)
        q.update({k: v for k, v in config.get("quad3d", {}).items() if not isinstance(v, dict)})
        h = dict(HOVER_DEFAULTS)
        h.update(config.get("quad3d", {}).get("hover", {}))
        self.where = where
        self.mass = float(q["mass"])
        self.arm = float(q["arm"])
        self.inertia = np.array(q["inertia"], dtype=np.float64)
        self.kf = float(q["kf"])
        self.km = float(q["km"])
        self.thrust_to_weight = float(q["thrust_to_weight"])
        self.gravity = float(q["gravity"])
        self.physics_hz = int(q["physics_hz"])
        self.control_hz = int(q["control_hz"])
        if self.control_hz <= 0 or self.physics_hz % self.control_hz:
            raise ModelError(f"{where}: quad3d.physics_hz must be a multiple of quad3d.control_hz")
        self.action_map = str(q["action_map"])
        self.motor_range = float(q["motor_range"])
        self.motor_expo = float(q["motor_expo"])
        self.motor_tau = float(q["motor_tau"])
        self.error_integral_s = float(q["error_integral_s"])
        self.drag = np.array(q["drag"], dtype=np.float64)
        self.body_half = np.array(q["body_half"], dtype=np.float64)
        self.success_radius = float(q["success_radius"])
        self.success_hold_s = float(q["success_hold_s"])
        self.max_tilt_deg = float(q["max_tilt_deg"])
        self.target = np.array(h["target"], dtype=np.float64)
        self.spawn_xy = float(h["spawn_xy"])
        self.duration_s = float(h["duration_s"])
        self.bounds_min = np.array(h["bounds_min"], dtype=np.float64)
        self.bounds_max = np.array(h["bounds_max"], dtype=np.float64)
        self.hover_rpm = math.sqrt(self.mass * self.gravity / (4.0 * self.kf))
        self.max_rpm = self.hover_rpm * math.sqrt(self.thrust_to_weight)
        d = self.arm / math.sqrt(2.0)
        self.rotors = np.array([[d, d, 0.0], [d, -d, 0.0], [-d, -d, 0.0], [-d, d, 0.0]])

    @property
    def substeps(self):
        """Physics steps per control step."""
        return self.physics_hz // self.control_hz

    @property
    def weight(self):
        """Nominal weight, N."""
        return self.mass * self.gravity

    @property
    def rest_height(self):
        """Height of the centre when resting on the ground (the floor of the contact model), m."""
        return float(self.body_half[2])

    @property
    def episode_steps(self):
        """Hover episode length, control steps."""
        return int(round(self.duration_s * self.control_hz))

    @property
    def hold_steps(self):
        """Control steps the drone must stay within the success radius at the end."""
        return int(round(self.success_hold_s * self.control_hz))


class ActionMap:
    """How an action a in [-1, 1] becomes a rotor command, from the `action_map` metadata."""

    def __init__(self, spec, where="action_map"):
        if isinstance(spec, str):
            try:
                spec = json.loads(spec)
            except json.JSONDecodeError as e:
                raise ModelError(f"{where}: not JSON: {e}") from e
        self.kind = spec.get("kind")
        if self.kind not in ("rpm_around_hover", "thrust_fraction"):
            raise ModelError(f"{where}: kind {self.kind!r} is not rpm_around_hover or "
                             "thrust_fraction")
        for key in ("hover_rpm", "max_rpm"):
            if not isinstance(spec.get(key), (int, float)):
                raise ModelError(f"{where}: expected a number at key {key!r}")
        self.hover_rpm = float(spec["hover_rpm"])
        self.max_rpm = float(spec["max_rpm"])
        if self.kind == "rpm_around_hover":
            if not isinstance(spec.get("range"), (int, float)):
                raise ModelError(f"{where}: rpm_around_hover needs a number at key 'range'")
            self.range = float(spec["range"])
            expo = spec.get("expo", 0.0)
            if not isinstance(expo, (int, float)) or not 0.0 <= expo < 1.0:
                raise ModelError(f"{where}: expected a number in [0, 1) at key 'expo'")
            self.expo = float(expo)
        if spec.get("rotor_order", ROTOR_ORDER) != ROTOR_ORDER:
            raise ModelError(f"{where}: rotor_order {spec['rotor_order']} is not {ROTOR_ORDER}")
        if spec.get("spin", SPIN) != SPIN:
            raise ModelError(f"{where}: spin {spec['spin']} is not {SPIN}")

    @staticmethod
    def from_airframe(air):
        """The map an airframe's config describes (for flights without a checkpoint)."""
        spec = {"kind": air.action_map, "hover_rpm": air.hover_rpm, "max_rpm": air.max_rpm,
                "range": air.motor_range, "expo": air.motor_expo}
        return ActionMap(spec)

    def rpm(self, action):
        """Rotor commands (RPM) for actions `action` (any shape), clamped to [-1, 1] first."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if self.kind == "rpm_around_hover":
            curved = (1.0 - self.expo) * a + self.expo * a ** 3
            return np.clip(self.hover_rpm * (1.0 + self.range * curved), 0.0, self.max_rpm)
        return self.max_rpm * np.sqrt((a + 1.0) / 2.0)

    def action(self, rpm):
        """The action that asks for `rpm` (the inverse map, clamped to [-1, 1])."""
        rpm = np.asarray(rpm, dtype=np.float64)
        if self.kind == "rpm_around_hover":
            y = np.clip((rpm / self.hover_rpm - 1.0) / self.range, -1.0, 1.0)
            a = y.copy()
            for _ in range(30):   # Newton on (1 - e) a + e a^3 = y, increasing for e < 1
                a = a - ((1.0 - self.expo) * a + self.expo * a ** 3 - y) / (
                    (1.0 - self.expo) + 3.0 * self.expo * a ** 2)
        else:
            a = 2.0 * (rpm / self.max_rpm) ** 2 - 1.0
        return np.clip(a, -1.0, 1.0)


def quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z), shapes (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_to_matrix(q):
    """Rotation matrices (N, 3, 3) body->world of unit quaternions (N, 4); R[:, r, c] is world
    component r of body axis c."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


class QuadBatch:
    """N quadrotors of one airframe, each with its own perturbation, stepped together.

    State: `p` (N, 3) m, `v` (N, 3) m/s world, `q` (N, 4) body->world (w, x, y, z), `w` (N, 3)
    rad/s body, `rpm` (N, 4). Per episode: `mass_scale`, `thrust_scale`, `tau` (s) and `wind`
    (N, 3) N, all of shape (N,) or broadcastable.
    """

    def __init__(self, air, positions, mass_scale=1.0, thrust_scale=1.0, tau=None, wind=None,
                 rk4_per_physics_step=1, ground=True):
        n = len(positions)
        self.air = air
        self.n = n
        self.p = np.array(positions, dtype=np.float64).reshape(n, 3)
        self.v = np.zeros((n, 3))
        self.q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.w = np.zeros((n, 3))
        self.rpm = np.full((n, 4), air.hover_rpm)
        self.mass = air.mass * np.broadcast_to(np.asarray(mass_scale, dtype=np.float64), (n,))
        self.kf = air.kf * np.broadcast_to(np.asarray(thrust_scale, dtype=np.float64), (n,))
        tau = air.motor_tau if tau is None else tau
        self.tau = np.broadcast_to(np.asarray(tau, dtype=np.float64), (n,)).copy()
        self.wind = np.zeros((n, 3)) if wind is None else np.broadcast_to(
            np.asarray(wind, dtype=np.float64), (n, 3)).copy()
        self.rk4 = int(rk4_per_physics_step)
        self.ground = ground

    def rotation(self):
        """Body->world rotation matrices, (N, 3, 3)."""
        return quat_to_matrix(self.q)

    def angvel_body(self):
        """Body angular velocity, (N, 3) rad/s."""
        return self.w

    def tilt(self):
        """Angle between the body's up axis and world up, (N,) rad."""
        return np.arccos(np.clip(self.rotation()[:, 2, 2], -1.0, 1.0))

    def _forces(self, rpm):
        """Total thrust (N,) and body torque (N, 3) of rotor speeds `rpm`."""
        f = self.kf[:, None] * rpm * rpm
        torque = np.cross(self.air.rotors[None, :, :], np.stack(
            [np.zeros_like(f), np.zeros_like(f), f], axis=-1)).sum(axis=1)
        torque[:, 2] += self.air.km * (rpm * rpm) @ YAW_SIGNS
        return f.sum(axis=1), torque

    def _derivative(self, v, q, w, thrust, torque):
        r = quat_to_matrix(q)
        vb = np.einsum("nrc,nr->nc", r, v)
        f_body = -self.air.drag[None, :] * vb
        f_body[:, 2] += thrust
        acc = np.einsum("nrc,nc->nr", r, f_body) + self.wind
        acc = acc / self.mass[:, None]
        acc[:, 2] -= self.air.gravity
        inertia = self.air.inertia[None, :]
        wdot = (torque - np.cross(w, inertia * w)) / inertia
        wq = np.concatenate([np.zeros((len(w), 1)), w], axis=1)
        qdot = 0.5 * quat_mul(q, wq)
        return v, acc, qdot, wdot

    def _rk4(self, h, thrust, torque):
        p, v, q, w = self.p, self.v, self.q, self.w
        k1 = self._derivative(v, q, w, thrust, torque)
        k2 = self._derivative(v + 0.5 * h * k1[1], q + 0.5 * h * k1[2], w + 0.5 * h * k1[3],
                              thrust, torque)
        k3 = self._derivative(v + 0.5 * h * k2[1], q + 0.5 * h * k2[2], w + 0.5 * h * k2[3],
                              thrust, torque)
        k4 = self._derivative(v + h * k3[1], q + h * k3[2], w + h * k3[3], thrust, torque)
        comb = [(a + 2 * b + 2 * c + d) * (h / 6.0) for a, b, c, d in zip(k1, k2, k3, k4)]
        self.p = p + comb[0]
        self.v = v + comb[1]
        q = q + comb[2]
        self.q = q / np.linalg.norm(q, axis=1, keepdims=True)
        self.w = w + comb[3]

    def _contact(self, thrust):
        """The floor: no sinking below it; at rest and level on it while thrust < weight."""
        floor = self.air.rest_height
        on = self.p[:, 2] <= floor + 1e-9
        if not on.any():
            return
        self.p[on, 2] = floor
        self.v[on, 2] = np.maximum(self.v[on, 2], 0.0)
        lift = thrust * self.rotation()[:, 2, 2] + self.wind[:, 2]
        held = on & (lift < self.mass * self.air.gravity)
        if held.any():
            self.v[held] = 0.0
            self.w[held] = 0.0
            # Level, keeping the heading.
            qh = self.q[held]
            yaw = np.arctan2(2 * (qh[:, 0] * qh[:, 3] + qh[:, 1] * qh[:, 2]),
                             1 - 2 * (qh[:, 2] ** 2 + qh[:, 3] ** 2))
            self.q[held] = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)

    def step(self, rpm_cmd, active=None):
        """One control step holding the rotor commands `rpm_cmd` (N, 4); episodes where `active`
        is False are left as they are."""
        air = self.air
        dt = 1.0 / air.physics_hz
        alpha = np.where(self.tau > 0.0, 1.0 - np.exp(-dt / np.maximum(self.tau, 1e-12)), 1.0)
        cmd = np.asarray(rpm_cmd, dtype=np.float64)
        saved = None
        if active is not None and not np.all(active):
            saved = (self.p.copy(), self.v.copy(), self.q.copy(), self.w.copy(),
                     self.rpm.copy())
        for _ in range(air.substeps):
            self.rpm = self.rpm + alpha[:, None] * (cmd - self.rpm)
            thrust, torque = self._forces(self.rpm)
            for _ in range(self.rk4):
                self._rk4(dt / self.rk4, thrust, torque)
                if self.ground:
                    self._contact(thrust)
        if saved is not None:
            keep = ~np.asarray(active)
            for name, old in zip(("p", "v", "q", "w", "rpm"), saved):
                getattr(self, name)[keep] = old[keep]


def load_onnx_metadata(path):
    """(metadata dict, onnxruntime session) of an exported policy; errors name the file."""
    try:
        import onnxruntime as ort
    except ModuleNotFoundError as e:
        raise ModelError("running an ONNX policy needs onnxruntime (pip install onnxruntime)") \
            from e
    try:
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own exception types
        raise ModelError(f"{path}: cannot load as ONNX: {e}") from e
    return dict(sess.get_modelmeta().custom_metadata_map), sess


def load_safetensors_metadata(path):
    """The metadata of a .safetensors checkpoint (its JSON header's __metadata__)."""
    try:
        with open(path, "rb") as f:
            n = int.from_bytes(f.read(8), "little")
            header = json.loads(f.read(n))
    except (OSError, ValueError) as e:
        raise ModelError(f"{path}: cannot read a safetensors header: {e}") from e
    return header.get("__metadata__", {})


def checkpoint_facts(meta, where):
    """(Airframe, ActionMap, observation names) from checkpoint metadata."""
    for key in ("config", "observation", "action_map"):
        if key not in meta:
            raise ModelError(f"{where}: metadata has no {key!r} (exported by an older "
                             "flightschool?)")
    config = parse_toml(meta["config"], f"{where}: metadata 'config'")
    env = config.get("env", {}).get("name")
    if env != "hover3d":
        raise ModelError(f"{where}: env.name is {env!r}; this simulator flies hover3d policies")
    try:
        names = json.loads(meta["observation"])
    except json.JSONDecodeError as e:
        raise ModelError(f"{where}: metadata 'observation' is not JSON: {e}") from e
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ModelError(f"{where}: metadata 'observation' must be a JSON list of names")
    return (Airframe(config, where), ActionMap(meta["action_map"], f"{where}: action_map"),
            names)


def main():  # pragma: no cover - a tiny smoke run
    air = Airframe({})
    sim = QuadBatch(air, [[0, 0, 1]] * 2)
    for _ in range(30):
        sim.step(np.full((2, 4), air.hover_rpm))
    print("hover 1 s: z =", sim.p[:, 2])
    return 0


if __name__ == "__main__":
    sys.exit(main())
