//! A second, independent dynamics model of the quadrotor, and rapier checked against it.
//!
//! The model below integrates the Newton–Euler equations of a rigid body itself, in f64 and
//! without rapier: position and world-frame velocity, a unit quaternion for the attitude
//! (renormalised after every step), and the body-frame Euler equation
//! I·ω̇ = τ − ω × (I·ω) with the diagonal inertia of the config. The forces are gravity, each
//! rotor's kf·ω² along the body's z axis at its position (X layout, rotors on the diagonals at
//! arm/√2), the yaw reaction ±km·ω² of the rotor table in the `quad3d` module docs, and the
//! optional linear body drag. Motor lag is the first-order update of
//! `Quadrotor::apply`, once per physics step: ω ← ω + (1 − e^(−dt/τ))·(cmd − ω). Within a physics
//! step the rotor speeds are held and the state is advanced by classical fourth-order
//! Runge–Kutta with [`RK4_PER_PHYSICS_STEP`] stages of dt/4, so the model's own integration error
//! is orders of magnitude below rapier's.
//!
//! Rapier (through `QuadSim::step_rpm`) is flown with the same rotor commands, held over each
//! control step, from the same state: at rest at z = 2 m (the ground, at z = 0, is never touched).
//!
//! ## Tolerance, and why
//! Rapier integrates semi-implicitly (symplectic Euler: velocity first, then the pose with the new
//! velocity, the rotation through a linearised quaternion update) at `physics_hz`, with each
//! step's forces computed once from the pose at its start. That is a first-order method: using the
//! end-of-step velocity over the whole step puts the pose about a·t·dt/2 ahead of the exact one
//! after accelerating at a for t (angular: α·t·dt/2). For these manoeuvres (linear accelerations
//! up to 1 m/s², angular up to 12 rad/s² over 0.5 s) at dt = 1/240 s that is millimetres and a few
//! mrad, while the model's own error (RK4, ∝ dt⁴, at dt/4) is below 1e-7 in every quantity
//! ([`the_model_has_converged`]). On top of that, rapier's f32
//! gyroscopic step lets a steady spin gain about 3e-7 of its rate per physics step (the yaw
//! sequence's 6 rad/s gains 0.6 mrad/s over 1.3 s at 240 Hz, twice that at 480 Hz): round-off,
//! not dynamics, and the reason the yaw sequence is left out of the dt-scaling check.
//!
//! Measured maximum differences over 2 s (60 control steps), the worst over the sequences of
//! [`sequences`] and the three configs of [`configs`] (`cargo test --release --test newton_euler
//! -- --nocapture` prints each): position 2.1 mm (motor-lag roll doublet), velocity 2.6 mm/s
//! (same), attitude 4.1 mrad (motor-lag yaw spin, 9 rad turned), body rate 1.5 mrad/s (the
//! 480 Hz variant's yaw spin). The tolerances ([`TOL_POSITION`] …) are 3–4× these. They are far
//! below what a modelling mistake gives here (a wrong sign, lever arm, inertia axis or torque
//! constant shows as tenths of a rad/s or more: every manoeuvre moves the body by more than
//! 0.1 rad, rad/s or m/s, see [`the_manoeuvres_are_not_trivial`], a 10% error of a constant is
//! then ≥ 10 mrad/s, and a sign error is the whole motion), and rapier's part of the
//! difference halves when `physics_hz` doubles ([`rapier_error_is_first_order_in_dt`]), so what
//! is left is rapier's step size, not a difference in the physics.

use flightschool::config::{Config, Quad3dConfig};
use flightschool::worlds::quad3d::QuadSim;
use rapier3d::prelude::{Rotation, Vector};

/// Start height of every flight, m: high enough that no sequence reaches the ground.
const START_Z: f64 = 2.0;
/// RK4 steps per physics step.
const RK4_PER_PHYSICS_STEP: u32 = 4;
/// Largest position difference allowed, m.
const TOL_POSITION: f64 = 0.008;
/// Largest velocity difference allowed, m/s.
const TOL_VELOCITY: f64 = 0.010;
/// Largest attitude difference allowed (angle of the relative rotation), rad.
const TOL_ATTITUDE: f64 = 0.015;
/// Largest body angular velocity difference allowed, rad/s.
const TOL_ANGVEL: f64 = 0.006;

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn sub(a: V3, b: V3) -> V3 {
    add(a, scale(b, -1.0))
}

/// Quaternion (w, x, y, z), body → world.
type Q = [f64; 4];

fn qmul(a: Q, b: Q) -> Q {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// Rotates body vector `v` into the world frame.
fn rotate(q: Q, v: V3) -> V3 {
    let p = qmul(
        qmul(q, [0.0, v[0], v[1], v[2]]),
        [q[0], -q[1], -q[2], -q[3]],
    );
    [p[1], p[2], p[3]]
}

/// Rotates world vector `v` into the body frame.
fn unrotate(q: Q, v: V3) -> V3 {
    rotate([q[0], -q[1], -q[2], -q[3]], v)
}

/// The rigid-body state.
#[derive(Clone, Copy, Debug)]
struct State {
    p: V3,
    v: V3,
    q: Q,
    /// Angular velocity, body frame.
    w: V3,
}

impl State {
    fn plus(&self, d: &State, h: f64) -> State {
        State {
            p: add(self.p, scale(d.p, h)),
            v: add(self.v, scale(d.v, h)),
            q: std::array::from_fn(|i| self.q[i] + h * d.q[i]),
            w: add(self.w, scale(d.w, h)),
        }
    }
}

/// The independent model: constants from a `Quad3dConfig`, rotor speeds and the state.
struct NewtonEuler {
    mass: f64,
    inertia: V3,
    kf: f64,
    km: f64,
    gravity: f64,
    drag: V3,
    tau: f64,
    rotors: [V3; 4],
    /// Yaw reaction sign per rotor, from the rotor table (0 and 2 clockwise: +z).
    yaw_sign: [f64; 4],
    physics_dt: f64,
    substeps: u32,
    /// RK4 steps per physics step.
    rk4_steps: u32,
    rpm: [f64; 4],
    s: State,
}

impl NewtonEuler {
    fn new(cfg: &Quad3dConfig, position: V3) -> NewtonEuler {
        let d = cfg.arm as f64 / 2f64.sqrt();
        let mass = cfg.mass as f64;
        let kf = cfg.kf as f64;
        let hover = (mass * cfg.gravity as f64 / (4.0 * kf)).sqrt();
        NewtonEuler {
            mass,
            inertia: cfg.inertia.map(f64::from),
            kf,
            km: cfg.km as f64,
            gravity: cfg.gravity as f64,
            drag: cfg.drag.map(f64::from),
            tau: cfg.motor_tau as f64,
            rotors: [[d, d, 0.0], [d, -d, 0.0], [-d, -d, 0.0], [-d, d, 0.0]],
            yaw_sign: [1.0, -1.0, 1.0, -1.0],
            physics_dt: 1.0 / cfg.physics_hz as f64,
            substeps: cfg.physics_hz / cfg.control_hz,
            rk4_steps: RK4_PER_PHYSICS_STEP,
            rpm: [hover; 4],
            s: State {
                p: position,
                v: [0.0; 3],
                q: [1.0, 0.0, 0.0, 0.0],
                w: [0.0; 3],
            },
        }
    }

    /// Time derivative of `s` with the rotors at `self.rpm`.
    fn derivative(&self, s: &State) -> State {
        let mut thrust = 0.0;
        let mut torque = [0.0; 3];
        for i in 0..4 {
            let f = self.kf * self.rpm[i] * self.rpm[i];
            thrust += f;
            torque = add(torque, cross(self.rotors[i], [0.0, 0.0, f]));
            torque[2] += self.yaw_sign[i] * self.km * self.rpm[i] * self.rpm[i];
        }
        let vb = unrotate(s.q, s.v);
        let f_body = [
            -self.drag[0] * vb[0],
            -self.drag[1] * vb[1],
            thrust - self.drag[2] * vb[2],
        ];
        let acc = add(
            scale(rotate(s.q, f_body), 1.0 / self.mass),
            [0.0, 0.0, -self.gravity],
        );
        let i = self.inertia;
        let iw = [i[0] * s.w[0], i[1] * s.w[1], i[2] * s.w[2]];
        let net = sub(torque, cross(s.w, iw));
        let wdot = [net[0] / i[0], net[1] / i[1], net[2] / i[2]];
        let qdot = qmul(s.q, [0.0, s.w[0], s.w[1], s.w[2]]).map(|c| 0.5 * c);
        State {
            p: s.v,
            v: acc,
            q: qdot,
            w: wdot,
        }
    }

    fn rk4(&mut self, h: f64) {
        let s = self.s;
        let k1 = self.derivative(&s);
        let k2 = self.derivative(&s.plus(&k1, h / 2.0));
        let k3 = self.derivative(&s.plus(&k2, h / 2.0));
        let k4 = self.derivative(&s.plus(&k3, h));
        let mut n = s;
        for (k, c) in [(k1, 1.0), (k2, 2.0), (k3, 2.0), (k4, 1.0)] {
            n = n.plus(&k, h * c / 6.0);
        }
        let len = n.q.iter().map(|c| c * c).sum::<f64>().sqrt();
        n.q = n.q.map(|c| c / len);
        self.s = n;
    }

    /// One control step holding the rotor commands `cmd` (RPM).
    fn step_rpm(&mut self, cmd: [f32; 4]) {
        let dt = self.physics_dt;
        let alpha = if self.tau > 0.0 {
            1.0 - (-dt / self.tau).exp()
        } else {
            1.0
        };
        for _ in 0..self.substeps {
            for (w, c) in self.rpm.iter_mut().zip(cmd) {
                *w += alpha * (c as f64 - *w);
            }
            for _ in 0..self.rk4_steps {
                self.rk4(dt / self.rk4_steps as f64);
            }
        }
    }
}

/// Largest differences between rapier and the model over a flight.
#[derive(Debug, Default, Clone, Copy)]
struct Errors {
    position: f64,
    velocity: f64,
    attitude: f64,
    angvel: f64,
}

impl Errors {
    fn max(self, o: Errors) -> Errors {
        Errors {
            position: self.position.max(o.position),
            velocity: self.velocity.max(o.velocity),
            attitude: self.attitude.max(o.attitude),
            angvel: self.angvel.max(o.angvel),
        }
    }
}

fn v64(v: Vector) -> V3 {
    [v.x as f64, v.y as f64, v.z as f64]
}

/// The differences between rapier's state and the model's now.
fn compare(sim: &QuadSim, m: &NewtonEuler) -> Errors {
    let s = sim.state();
    let r = s.rotation;
    let qr = [r.w as f64, r.x as f64, r.y as f64, r.z as f64];
    let len = qr.iter().map(|c| c * c).sum::<f64>().sqrt();
    let qr = qr.map(|c| c / len);
    let q = m.s.q;
    // Angle of the relative rotation q_rapier⁻¹·q_model: 2·atan2(|vector part|, |scalar part|)
    // (well conditioned near zero, unlike 2·acos of the dot product with f32 inputs).
    let rel = qmul([qr[0], -qr[1], -qr[2], -qr[3]], q);
    let attitude = 2.0 * norm([rel[1], rel[2], rel[3]]).atan2(rel[0].abs());
    Errors {
        position: norm(sub(v64(s.position), m.s.p)),
        velocity: norm(sub(v64(s.velocity), m.s.v)),
        attitude,
        angvel: norm(sub(v64(s.angvel_body()), m.s.w)),
    }
}

/// Flies `commands` (RPM per control step) in rapier and in the model from rest at (0, 0, [`START_Z`]);
/// returns the largest differences and the final states (rapier's, the model's).
fn fly(cfg: &Quad3dConfig, commands: &[[f32; 4]]) -> (Errors, QuadSim, NewtonEuler) {
    let mut sim = QuadSim::new(
        cfg,
        &[],
        Vector::new(0.0, 0.0, START_Z as f32),
        Rotation::IDENTITY,
    );
    let mut model = NewtonEuler::new(cfg, [0.0, 0.0, START_Z]);
    let mut worst = Errors::default();
    for &cmd in commands {
        sim.step_rpm(cmd);
        model.step_rpm(cmd);
        assert!(
            sim.state().position.z > 0.2,
            "the flight must stay in the air"
        );
        worst = worst.max(compare(&sim, &model));
    }
    (worst, sim, model)
}

/// A small deterministic generator (xorshift64*) for the seeded sequence.
struct Xorshift(u64);

impl Xorshift {
    /// Uniform in [−1, 1].
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40;
        (u as f64 / (1u64 << 24) as f64 * 2.0 - 1.0) as f32
    }
}

/// The command sequences (name, RPM per control step) for `steps` control steps of `cfg`'s
/// airframe: hover, a climb, roll, pitch and yaw doublets, and a seeded random sequence.
fn sequences(cfg: &Quad3dConfig, steps: usize) -> Vec<(&'static str, Vec<[f32; 4]>)> {
    let h = (cfg.mass * cfg.gravity / (4.0 * cfg.kf)).sqrt();
    let at = |f: [f32; 4]| f.map(|x| h * (1.0 + x));
    // A doublet on the rotors with signs `s`: +δ for 3 steps, −δ for 3, then hover.
    let doublet = |s: [f32; 4], d: f32| -> Vec<[f32; 4]> {
        (0..steps)
            .map(|t| match t {
                3..=5 => at(s.map(|x| x * d)),
                6..=8 => at(s.map(|x| -x * d)),
                _ => at([0.0; 4]),
            })
            .collect()
    };
    // Seeded: every 3 control steps a new collective offset (±3%) and, per rotor, the change of
    // a random level (±0.4%), so the body rates stay bounded while all three axes are excited.
    let mut rng = Xorshift(0x5EED_2024);
    let mut level = [0.0f32; 4];
    let mut held = [0.0f32; 4];
    let random: Vec<[f32; 4]> = (0..steps)
        .map(|t| {
            if t % 3 == 0 {
                let common = 0.03 * rng.next();
                let next: [f32; 4] = std::array::from_fn(|_| 0.004 * rng.next());
                held = std::array::from_fn(|i| common + next[i] - level[i]);
                level = next;
            }
            at(held)
        })
        .collect();
    vec![
        ("hover", vec![at([0.0; 4]); steps]),
        (
            "climb",
            (0..steps)
                .map(|t| at([if t < steps / 2 { 0.05 } else { 0.0 }; 4]))
                .collect(),
        ),
        ("roll doublet", doublet([1.0, -1.0, -1.0, 1.0], 0.01)),
        ("pitch doublet", doublet([-1.0, -1.0, 1.0, 1.0], 0.01)),
        (
            "yaw",
            (0..steps)
                .map(|t| at([0.02, -0.02, 0.02, -0.02].map(|x| if t < 15 { x } else { 0.0 })))
                .collect(),
        ),
        ("random", random),
    ]
}

/// The configs flown: the default airframe, the default with motor lag τ = 0.05 s, and a heavier,
/// longer-armed variant with drag and motor lag at 480 Hz physics.
fn configs() -> Vec<(&'static str, Quad3dConfig)> {
    let base = Config::default().quad3d;
    vec![
        ("default", base.clone()),
        (
            "motor lag 0.05 s",
            Quad3dConfig {
                motor_tau: 0.05,
                ..base.clone()
            },
        ),
        (
            "variant at 480 Hz",
            Quad3dConfig {
                mass: 0.034,
                arm: 0.046,
                inertia: [1.7e-5, 1.9e-5, 3.0e-5],
                kf: 3.5e-10,
                km: 9.0e-12,
                drag: [0.01, 0.012, 0.02],
                motor_tau: 0.03,
                physics_hz: 480,
                ..base
            },
        ),
    ]
}

#[test]
fn rapier_agrees_with_an_independent_newton_euler_model() {
    let mut overall = Errors::default();
    for (cname, cfg) in configs() {
        let steps = 2 * cfg.control_hz as usize;
        for (sname, cmds) in sequences(&cfg, steps) {
            let (e, sim, _) = fly(&cfg, &cmds);
            let s = sim.state();
            println!(
                "{cname:<18} {sname:<14} max |Δp| {:.2} mm, |Δv| {:.2} mm/s, attitude {:.2} mrad, \
                 |Δω| {:.2} mrad/s (end: z {:.2} m, tilt {:.1}°, |ω| {:.2} rad/s)",
                e.position * 1e3,
                e.velocity * 1e3,
                e.attitude * 1e3,
                e.angvel * 1e3,
                s.position.z,
                s.tilt().to_degrees(),
                s.angvel_world.length(),
            );
            assert!(
                e.position < TOL_POSITION
                    && e.velocity < TOL_VELOCITY
                    && e.attitude < TOL_ATTITUDE
                    && e.angvel < TOL_ANGVEL,
                "{cname}, {sname}: rapier and the Newton–Euler model differ by {e:?}"
            );
            overall = overall.max(e);
        }
    }
    println!("worst over all: {overall:?}");
}

#[test]
fn the_manoeuvres_are_not_trivial() {
    // The agreement above means something only if the flights move: each sequence must leave
    // the model measurably away from a hover (except hover itself).
    let cfg = Config::default().quad3d;
    for (name, cmds) in sequences(&cfg, 60) {
        let mut m = NewtonEuler::new(&cfg, [0.0, 0.0, 1.0]);
        let mut moved: f64 = 0.0;
        for &c in &cmds {
            m.step_rpm(c);
            let tilt = 2.0 * (m.s.q[1].hypot(m.s.q[2])).asin();
            moved = moved.max(norm(m.s.w)).max(tilt).max(norm(m.s.v));
        }
        if name == "hover" {
            assert!(moved < 1e-4, "hover moved: {moved}");
        } else {
            assert!(moved > 0.1, "{name} barely moves: {moved}");
        }
    }
}

#[test]
fn rapier_error_is_first_order_in_dt() {
    // Doubling the physics rate halves rapier's difference from the model (first-order
    // integration), so the tolerance above is rapier's step size, not a modelling difference.
    let base = Config::default().quad3d;
    let error = |hz: u32| {
        let cfg = Quad3dConfig {
            physics_hz: hz,
            ..base.clone()
        };
        sequences(&cfg, 60)
            .iter()
            .filter(|(name, _)| !matches!(*name, "hover" | "climb" | "yaw"))
            .map(|(_, cmds)| fly(&cfg, cmds).0)
            .fold(Errors::default(), Errors::max)
    };
    let (e240, e480) = (error(240), error(480));
    println!("worst over the manoeuvres: 240 Hz {e240:?}, 480 Hz {e480:?}");
    for (a, b, what) in [
        (e240.position, e480.position, "position"),
        (e240.attitude, e480.attitude, "attitude"),
        (e240.angvel, e480.angvel, "angular velocity"),
    ] {
        let ratio = a / b;
        assert!(
            (1.5..3.0).contains(&ratio),
            "{what}: error ratio 240 Hz / 480 Hz = {ratio:.2}, expected about 2"
        );
    }
}

#[test]
fn sign_conventions_of_the_rotor_table_hold_in_both_models() {
    // More thrust on the left pair (0, 3) rolls positive about +x, on the back pair (2, 3)
    // pitches positive about +y (nose down, then forward acceleration), on the clockwise pair
    // (0, 2) yaws positive about +z.
    let cfg = Config::default().quad3d;
    let h = (cfg.mass * cfg.gravity / (4.0 * cfg.kf)).sqrt();
    let cases: [([f32; 4], usize); 3] = [
        ([1.0, -1.0, -1.0, 1.0], 0),
        ([-1.0, -1.0, 1.0, 1.0], 1),
        ([1.0, -1.0, 1.0, -1.0], 2),
    ];
    for (signs, axis) in cases {
        let cmd = signs.map(|s| h * (1.0 + 0.05 * s));
        let mut cmds = vec![cmd];
        cmds.extend(vec![[h; 4]; 5]);
        let (_, sim, m) = fly(&cfg, &cmds);
        let wr = v64(sim.state().angvel_body());
        for (name, w) in [("rapier", wr), ("model", m.s.w)] {
            assert!(w[axis] > 0.1, "{name}: {signs:?} gives body rate {w:?}");
            for other in (0..3).filter(|&o| o != axis) {
                assert!(
                    w[other].abs() < 1e-3 * w[axis],
                    "{name}: {signs:?} gives {w:?}"
                );
            }
        }
        // The attitude turned the same way: the body axis about which it turned, in the world.
        let r = sim.state().rotation;
        let (ax, angle) = r.to_axis_angle();
        let q = m.s.q;
        assert!(
            angle > 0.01 && ax.to_array()[axis] > 0.99,
            "rapier {ax:?} {angle}"
        );
        assert!(q[1 + axis] > 0.005, "model quaternion {q:?}");
        if axis == 1 {
            // Nose down: the drone accelerates forward (+x) in both.
            assert!(sim.state().velocity.x > 0.0 && m.s.v[0] > 0.0);
        }
        if axis == 0 {
            // Left side up: the drone drifts to its right (−y).
            assert!(sim.state().velocity.y < 0.0 && m.s.v[1] < 0.0);
        }
    }
}

#[test]
fn the_model_has_converged() {
    // Four times finer RK4 steps change the model's flights by less than 1e-7 (m, m/s, rad,
    // rad/s): the model's own integration error is nothing next to the tolerances.
    let cfg = Quad3dConfig {
        motor_tau: 0.05,
        ..Config::default().quad3d
    };
    for (name, cmds) in sequences(&cfg, 60) {
        let mut coarse = NewtonEuler::new(&cfg, [0.0, 0.0, START_Z]);
        let mut fine = NewtonEuler::new(&cfg, [0.0, 0.0, START_Z]);
        fine.rk4_steps = 4 * RK4_PER_PHYSICS_STEP;
        let mut worst: f64 = 0.0;
        for &c in &cmds {
            coarse.step_rpm(c);
            fine.step_rpm(c);
            let (a, b) = (coarse.s, fine.s);
            let dq: f64 = (0..4).map(|i| (a.q[i] - b.q[i]).abs()).fold(0.0, f64::max);
            worst = worst
                .max(norm(sub(a.p, b.p)))
                .max(norm(sub(a.v, b.v)))
                .max(2.0 * dq)
                .max(norm(sub(a.w, b.w)));
        }
        assert!(
            worst < 1e-7,
            "{name}: RK4 at dt/4 and dt/16 differ by {worst:e}"
        );
    }
}
