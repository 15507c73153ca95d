//! A cascaded PID controller for the 3D quadrotor tasks, tuned for the Crazyflie-class airframe
//! of `[quad3d]`: the classical baseline beside the learned policies.
//!
//! One control step, per world:
//! 1. **Position → acceleration.** a = k_p·e − k_d·v + k_i·∫e, with e the goal error and v the
//!    velocity (world frame; relative to the goal's velocity where the goal moves, as in
//!    `track3d`, whose reference's acceleration, the second difference of the observation's
//!    first two points ahead, is added as a feed-forward); the integral runs on altitude (and, with a smaller gain, on the
//!    horizontal error, which a steady wind needs), only while the error is within
//!    [`PidGains::integral_zone_z`] (horizontally [`PidGains::integral_zone_xy`]) and the
//!    collective is not saturated in the error's direction (anti-windup), and its share of the
//!    acceleration is clamped.
//! 2. **Acceleration → attitude and collective.** The thrust must point along a + g·ẑ; its tilt
//!    from vertical is limited to [`PidGains::max_tilt_deg`]; the desired body z axis is that
//!    direction, the heading is kept (yaw is only damped: no task asks for one), and the
//!    collective thrust is m·(a_z + g) divided by the body z axis' vertical component.
//! 3. **Attitude → torque.** The geometric attitude error of “Geometric tracking control of a
//!    quadrotor UAV on SE(3)” (Lee, Leok, McClamroch): e_R = ½·(R_dᵀR − RᵀR_d)^∨, and
//!    τ = J·(−k_att·e_R − k_rate·ω − k_i,att·∫e_R) on roll and pitch with J the inertia (the
//!    clamped integral absorbs a steady torque such as unequal rotors'); yaw is rate-damped.
//! 4. **Mixer.** Collective and torques become four rotor thrusts through the X layout (motor 0
//!    front-left, 1 front-right, 2 back-right, 3 back-left; yaw reaction signs +, −, +, −). The
//!    attitude's differential thrust has priority: when a rotor would leave the thrust range the
//!    command map can reach, the collective gives way first, then the differential is scaled.
//! 5. **Inverse command map.** Each thrust becomes the action that asks for it under
//!    `quad3d.action_map` (`rpm_around_hover` with `quad3d.motor_range` and `quad3d.motor_expo`,
//!    clamped to [−1, 1], or `thrust_fraction`).
//!
//! Every constant it uses is the NOMINAL one of `config.quad3d` (mass, inertia, kf, km, arm,
//! gravity, thrust-to-weight): like a policy, it is not told a randomised airframe, and the
//! integral has to absorb a mass or thrust error. It reads the observation by field name, so it
//! follows any action-history length, and it ignores obstacles and range readings (it flies
//! straight at the current goal; `navigate3d` obstacles in the way are hit).
//!
//! Its only state per world is the integrals. A world's state starts afresh when the world starts
//! a new episode, which it sees in the observation: every episode starts with an all-zero action
//! history, and the history's newest entry otherwise repeats the controller's own last (clamped)
//! command, which is never exactly all zeros.

use crate::config::{ActionMapKind, Config, EnvName, Quad3dConfig};
use anyhow::{bail, Result};

/// The gains and limits of [`Pid`], with the tuned values as [`Default`]. Units: s, m, rad.
#[derive(Debug, Clone, PartialEq)]
pub struct PidGains {
    /// Horizontal position gain: desired acceleration per metre of error, 1/s².
    pub kp_xy: f32,
    /// Horizontal velocity damping, 1/s.
    pub kd_xy: f32,
    /// Horizontal integral gain (rejects a steady side force such as wind), 1/s³.
    pub ki_xy: f32,
    /// Vertical position gain, 1/s².
    pub kp_z: f32,
    /// Vertical velocity damping, 1/s.
    pub kd_z: f32,
    /// Altitude integral gain (absorbs a mass or thrust error), 1/s³.
    pub ki_z: f32,
    /// The altitude integral runs only while the altitude error is within this distance, m (so
    /// the climb from the ground winds nothing up); wide enough to hold the equilibrium error
    /// that a 25% thrust deficit leaves under the proportional term alone.
    pub integral_zone_z: f32,
    /// The horizontal integrals run only while the error on their axis is within this
    /// distance, m.
    pub integral_zone_xy: f32,
    /// Largest acceleration the altitude integral may contribute, m/s².
    pub max_integral_z: f32,
    /// Largest acceleration each horizontal integral may contribute, m/s².
    pub max_integral_xy: f32,
    /// Largest tilt of the commanded thrust from vertical, degrees.
    pub max_tilt_deg: f32,
    /// Attitude gain on roll and pitch: desired angular acceleration per radian of error, 1/s².
    pub k_att: f32,
    /// Body-rate damping on roll and pitch, 1/s.
    pub k_rate: f32,
    /// Attitude integral gain on roll and pitch (absorbs a steady torque, e.g. from rotors of
    /// unequal thrust), 1/s³.
    pub ki_att: f32,
    /// Largest angular acceleration the attitude integral may contribute, rad/s².
    pub max_integral_att: f32,
    /// Yaw-rate damping, 1/s.
    pub k_yaw_rate: f32,
    /// Share of the rotors' thrust range the yaw damping may use (yaw is the weakest axis and
    /// the least needed).
    pub yaw_share: f32,
    /// Fastest descent the position loop asks for, m/s: the vertical term is k_d·(v* − v) with
    /// v* = (k_p/k_d)·e clamped below at −max_descent_speed (so a landing touches down gently;
    /// climbs are not limited).
    pub max_descent_speed: f32,
}

impl Default for PidGains {
    fn default() -> Self {
        PidGains {
            kp_xy: 4.0,
            kd_xy: 3.2,
            ki_xy: 3.0,
            kp_z: 6.0,
            kd_z: 4.0,
            ki_z: 4.0,
            integral_zone_z: 0.6,
            integral_zone_xy: 0.3,
            max_integral_z: 4.0,
            max_integral_xy: 1.5,
            max_tilt_deg: 30.0,
            k_att: 40.0,
            k_rate: 9.0,
            ki_att: 10.0,
            max_integral_att: 20.0,
            k_yaw_rate: 4.0,
            yaw_share: 0.2,
            max_descent_speed: 0.2,
        }
    }
}

/// Where the fields the controller reads sit in one world's observation.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    obs_dim: usize,
    goal_error: [usize; 3],
    rotation: [usize; 9],
    velocity: [usize; 3],
    angular_velocity: [usize; 3],
    last_action: [usize; 4],
    /// The goal's velocity, where the goal moves (`track3d`).
    reference_velocity: Option<[usize; 3]>,
    /// The errors to the reference's next two points ahead, where the observation has them.
    reference_ahead: Option<([usize; 3], [usize; 3])>,
}

impl Layout {
    fn of(names: &[String], world: &str) -> Result<Layout> {
        let find = |name: String| -> Result<usize> {
            match names.iter().position(|n| *n == name) {
                Some(i) => Ok(i),
                None => bail!("--controller pid: the {world} observation has no field `{name}`"),
            }
        };
        let axes = |prefix: &str| -> Result<[usize; 3]> {
            Ok([
                find(format!("{prefix}x"))?,
                find(format!("{prefix}y"))?,
                find(format!("{prefix}z"))?,
            ])
        };
        let mut rotation = [0; 9];
        for (i, r) in rotation.iter_mut().enumerate() {
            *r = find(format!("rotation_{i}"))?;
        }
        let mut last_action = [0; 4];
        for (i, a) in last_action.iter_mut().enumerate() {
            *a = find(format!("action_t-1_{i}"))?;
        }
        Ok(Layout {
            obs_dim: names.len(),
            goal_error: axes("goal_error_")?,
            rotation,
            velocity: axes("velocity_")?,
            angular_velocity: axes("angular_velocity_body_")?,
            last_action,
            reference_velocity: axes("reference_velocity_").ok(),
            reference_ahead: axes("reference_error_t+1_")
                .and_then(|one| Ok((one, axes("reference_error_t+2_")?)))
                .ok(),
        })
    }
}

/// The nominal airframe and command map the controller plans with.
#[derive(Debug, Clone, PartialEq)]
struct Airframe {
    mass: f32,
    gravity: f32,
    inertia: [f32; 3],
    /// Rotor offset along body x and y, m (arm / √2).
    offset: f32,
    /// km / kf: yaw torque per newton of rotor thrust, m.
    yaw_per_thrust: f32,
    kf: f32,
    hover_rpm: f32,
    max_rpm: f32,
    map: ActionMapKind,
    motor_range: f32,
    motor_expo: f32,
    dt: f32,
}

impl Airframe {
    fn nominal(q: &Quad3dConfig) -> Airframe {
        let hover_rpm = (q.mass * q.gravity / (4.0 * q.kf)).sqrt();
        Airframe {
            mass: q.mass,
            gravity: q.gravity,
            inertia: q.inertia,
            offset: q.arm / std::f32::consts::SQRT_2,
            yaw_per_thrust: q.km / q.kf,
            kf: q.kf,
            hover_rpm,
            max_rpm: hover_rpm * q.thrust_to_weight.sqrt(),
            map: q.action_map,
            motor_range: q.motor_range,
            motor_expo: q.motor_expo,
            dt: 1.0 / q.control_hz as f32,
        }
    }

    /// The range of one rotor's thrust that the command map can reach, N.
    fn thrust_range(&self) -> (f32, f32) {
        let t = |rpm: f32| self.kf * rpm * rpm;
        match self.map {
            ActionMapKind::RpmAroundHover => {
                let lo = (self.hover_rpm * (1.0 - self.motor_range)).clamp(0.0, self.max_rpm);
                let hi = (self.hover_rpm * (1.0 + self.motor_range)).clamp(0.0, self.max_rpm);
                (t(lo), t(hi))
            }
            ActionMapKind::ThrustFraction => (0.0, t(self.max_rpm)),
        }
    }

    /// The action in [−1, 1] that asks one rotor for `thrust` newtons (the inverse of the
    /// command map, clamped).
    fn action_for(&self, thrust: f32) -> f32 {
        let thrust = thrust.max(0.0);
        let a = match self.map {
            ActionMapKind::RpmAroundHover => {
                let rpm = (thrust / self.kf).sqrt();
                if self.motor_range > 0.0 {
                    let curved = (rpm / self.hover_rpm - 1.0) / self.motor_range;
                    crate::config::inverse_expo_curve(curved, self.motor_expo)
                } else {
                    0.0
                }
            }
            ActionMapKind::ThrustFraction => {
                2.0 * thrust / (self.kf * self.max_rpm * self.max_rpm) - 1.0
            }
        };
        if a.is_finite() {
            a.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    }
}

/// What the controller remembers about one world.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct WorldState {
    /// ∫ goal error dt per world axis, m·s.
    integral: [f32; 3],
    /// ∫ attitude error dt about body x and y, rad·s.
    attitude_integral: [f32; 2],
    /// The last command sent, clamped as the world clamps it.
    last: [f32; 4],
    /// Whether the collective was at its top (+1) or bottom (−1) bound last step.
    saturated: i8,
    /// Whether a command has been sent since the state was (re)started.
    started: bool,
}

/// The cascaded PID controller of the module docs, for the worlds of one config.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    layout: Layout,
    airframe: Airframe,
    worlds: Vec<WorldState>,
    /// Time between the reference's points ahead in the observation, s (`track3d`).
    ahead_step_s: f32,
}

/// Whether the controller flies the world `name`: the quadrotor tasks (every 3D world but
/// `waypoints3d`).
pub fn flies(name: EnvName) -> bool {
    name.is_3d() && name != EnvName::Waypoints3d
}

type V3 = [f32; 3];

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalised(a: V3) -> V3 {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if n > 1e-9 {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    }
}

impl Pid {
    /// A controller for the world of `config` with `gains`; refuses, in one line, a world it
    /// does not fly (anything but `hover3d`, `navigate3d` and `mission3d`).
    pub fn new(config: &Config, gains: PidGains) -> Result<Pid> {
        let name = config.env.name;
        if !flies(name) {
            bail!(
                "--controller pid flies the quadrotor tasks hover3d, navigate3d, mission3d, track3d and delivery3d, not {}",
                config.world_label()
            );
        }
        let names = crate::worlds::kind(name).observation_names(config);
        Ok(Pid {
            gains,
            layout: Layout::of(&names, name.as_str())?,
            airframe: Airframe::nominal(&config.quad3d),
            worlds: Vec::new(),
            ahead_step_s: config.track3d.future_step_s,
        })
    }

    /// The gains.
    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// Forgets world `i`'s state (its integral), as at the start of an episode.
    pub fn reset(&mut self, i: usize) {
        if let Some(w) = self.worlds.get_mut(i) {
            *w = WorldState::default();
        }
    }

    /// Chooses the actions of every world whose observation is in `raw` (worlds side by side,
    /// each `obs_dim` values), four per world, into `actions`.
    pub fn act(&mut self, raw: &[f32], actions: &mut Vec<f32>) {
        let d = self.layout.obs_dim;
        let n = raw.len() / d;
        self.worlds.resize(n, WorldState::default());
        actions.clear();
        for (i, obs) in raw.chunks_exact(d).enumerate() {
            let mut state = self.worlds[i];
            let a = self.command(&mut state, obs);
            self.worlds[i] = state;
            actions.extend(a);
        }
    }

    /// The controller as an action chooser (the shape of `eval::ActFn`).
    pub fn into_actor(mut self) -> impl FnMut(&[f32], &mut Vec<f32>) -> candle_core::Result<()> {
        move |raw, actions| {
            self.act(raw, actions);
            Ok(())
        }
    }

    /// One world's command for observation `obs`, updating its state.
    fn command(&self, state: &mut WorldState, obs: &[f32]) -> [f32; 4] {
        let (g, l, af) = (&self.gains, &self.layout, &self.airframe);
        let read3 = |idx: &[usize; 3]| idx.map(|i| obs[i]);
        let previous = l.last_action.map(|i| obs[i]);
        if state.started && previous == [0.0; 4] && state.last != [0.0; 4] {
            // A new episode: its action history starts at zero.
            *state = WorldState::default();
        }
        let e = read3(&l.goal_error);
        // The damping acts on the velocity relative to the goal's (a moving reference's
        // velocity is its feed-forward).
        let mut v = read3(&l.velocity);
        if let Some(idx) = &l.reference_velocity {
            for (vk, rk) in v.iter_mut().zip(read3(idx)) {
                *vk -= rk;
            }
        }
        let w = read3(&l.angular_velocity);
        let r: [f32; 9] = l.rotation.map(|i| obs[i]);
        let m = |row: usize, col: usize| r[3 * row + col];

        // 1. Position → acceleration, with the anti-windup integral.
        let kp = [g.kp_xy, g.kp_xy, g.kp_z];
        let kd = [g.kd_xy, g.kd_xy, g.kd_z];
        let ki = [g.ki_xy, g.ki_xy, g.ki_z];
        let cap = [g.max_integral_xy, g.max_integral_xy, g.max_integral_z];
        let zone = [g.integral_zone_xy, g.integral_zone_xy, g.integral_zone_z];
        let mut acc = [0.0f32; 3];
        // A descent held to max_descent_speed winds nothing up: its error is meant to last.
        let descent = (g.kp_z / g.kd_z) * e[2];
        let limiting_descent = descent < -g.max_descent_speed;
        for k in 0..3 {
            let winding_up_z =
                k == 2 && ((state.saturated as f32) * e[2] > 0.0 || limiting_descent);
            if ki[k] > 0.0 && e[k].abs() < zone[k] && !winding_up_z {
                state.integral[k] += e[k] * af.dt;
                let limit = cap[k] / ki[k];
                state.integral[k] = state.integral[k].clamp(-limit, limit);
            }
            acc[k] = kp[k] * e[k] - kd[k] * v[k] + ki[k] * state.integral[k];
        }
        if limiting_descent {
            acc[2] += g.kd_z * (-g.max_descent_speed - descent);
        }
        // A moving reference's acceleration, as the second difference of its points ahead
        // (r(t + 2h) − 2·r(t + h) + r(t)) / h²: the feed-forward that keeps the error from
        // growing with the curve's acceleration.
        if let Some((one, two)) = &l.reference_ahead {
            let (e1, e2, h2) = (
                read3(one),
                read3(two),
                self.ahead_step_s * self.ahead_step_s,
            );
            for k in 0..3 {
                acc[k] += (e2[k] - 2.0 * e1[k] + e[k]) / h2;
            }
        }

        // 2. Acceleration → thrust direction (tilt limited) and collective.
        let vertical = (acc[2] + af.gravity).max(0.2 * af.gravity);
        let max_h = g.max_tilt_deg.to_radians().tan() * vertical;
        let h = (acc[0] * acc[0] + acc[1] * acc[1]).sqrt();
        let scale = if h > max_h { max_h / h } else { 1.0 };
        let z_d = normalised([acc[0] * scale, acc[1] * scale, vertical]);
        let body_z_up = m(2, 2).max(0.5);
        let collective = af.mass * vertical / body_z_up;

        // 3. Attitude → torque. Desired frame: z_d, keeping the current heading.
        let x_c = [m(0, 0), m(1, 0), m(2, 0)];
        let y_d = normalised(cross(z_d, x_c));
        let x_d = cross(y_d, z_d);
        // R_d columns are x_d, y_d, z_d; E = R_dᵀR, e_R = ½ (E − Eᵀ)^∨.
        let rd = |row: usize, col: usize| [x_d, y_d, z_d][col][row];
        let e_mat = |i: usize, j: usize| (0..3).map(|k| rd(k, i) * m(k, j)).sum::<f32>();
        let e_r = [
            0.5 * (e_mat(2, 1) - e_mat(1, 2)),
            0.5 * (e_mat(0, 2) - e_mat(2, 0)),
            0.5 * (e_mat(1, 0) - e_mat(0, 1)),
        ];
        if g.ki_att > 0.0 {
            let limit = g.max_integral_att / g.ki_att;
            for (i, e) in state.attitude_integral.iter_mut().zip(e_r) {
                *i = (*i + e * af.dt).clamp(-limit, limit);
            }
        }
        let alpha = [
            -g.k_att * e_r[0] - g.k_rate * w[0] - g.ki_att * state.attitude_integral[0],
            -g.k_att * e_r[1] - g.k_rate * w[1] - g.ki_att * state.attitude_integral[1],
            -g.k_yaw_rate * w[2],
        ];
        let tau = [
            af.inertia[0] * alpha[0],
            af.inertia[1] * alpha[1],
            af.inertia[2] * alpha[2],
        ];

        // 4. Mixer, attitude first.
        let (lo, hi) = af.thrust_range();
        let width = (hi - lo).max(0.0);
        let yaw_limit = g.yaw_share * width / 2.0;
        let yaw = (tau[2] / (4.0 * af.yaw_per_thrust)).clamp(-yaw_limit, yaw_limit);
        let roll = tau[0] / (4.0 * af.offset);
        let pitch = tau[1] / (4.0 * af.offset);
        // Signs per motor (front-left, front-right, back-right, back-left).
        const ROLL: [f32; 4] = [1.0, -1.0, -1.0, 1.0];
        const PITCH: [f32; 4] = [-1.0, -1.0, 1.0, 1.0];
        const YAW: [f32; 4] = [1.0, -1.0, 1.0, -1.0];
        let mut delta: [f32; 4] =
            std::array::from_fn(|i| ROLL[i] * roll + PITCH[i] * pitch + YAW[i] * yaw);
        let (dmin, dmax) = delta
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        if dmax - dmin > width && dmax > dmin {
            let s = width / (dmax - dmin);
            delta.iter_mut().for_each(|d| *d *= s);
        }
        let (dmin, dmax) = delta
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let wanted = collective / 4.0;
        let (bottom, top) = (lo - dmin, (hi - dmax).max(lo - dmin));
        let each = wanted.clamp(bottom, top);
        state.saturated = if wanted > top {
            1
        } else if wanted < bottom {
            -1
        } else {
            0
        };

        // 5. Thrusts → actions.
        let action: [f32; 4] = std::array::from_fn(|i| af.action_for(each + delta[i]));
        state.last = action;
        state.started = true;
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{run_episodes_with, summarise, EvalOptions};
    use crate::worlds::vehicles::quadrotor::Quadrotor;

    fn config(text: &str, sets: &[&str]) -> Config {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Config::from_toml_str(text, "x.toml", &sets).unwrap()
    }

    fn hover() -> Config {
        config("[env]\nname = \"hover3d\"\n", &[])
    }

    #[test]
    fn the_inverse_map_inverts_the_world_map() {
        for (map, expo) in [
            ("rpm_around_hover", 0.0),
            ("rpm_around_hover", 0.6),
            ("thrust_fraction", 0.0),
        ] {
            let c = config(
                "[env]\nname = \"hover3d\"\n",
                &[
                    &format!("quad3d.action_map=\"{map}\""),
                    "quad3d.motor_range=0.3",
                    &format!("quad3d.motor_expo={expo}"),
                ],
            );
            let af = Airframe::nominal(&c.quad3d);
            let q = Quadrotor::new(c.quad3d.clone());
            for a in [-0.9f32, -0.3, 0.0, 0.4, 0.95] {
                let rpm = q.command_to_rpm(a);
                let back = af.action_for(af.kf * rpm * rpm);
                assert!((back - a).abs() < 1e-4, "{map}: {a} -> {back}");
            }
            let (lo, hi) = af.thrust_range();
            assert!(lo < af.mass * af.gravity / 4.0 && af.mass * af.gravity / 4.0 < hi);
        }
    }

    #[test]
    fn level_at_the_target_it_commands_a_symmetric_hover() {
        let c = hover();
        let mut pid = Pid::new(&c, PidGains::default()).unwrap();
        let names = crate::worlds::kind(c.env.name).observation_names(&c);
        let mut obs = vec![0.0; names.len()];
        for i in [0, 4, 8] {
            obs[pid.layout.rotation[i]] = 1.0;
        }
        let mut a = Vec::new();
        pid.act(&obs, &mut a);
        assert_eq!(a.len(), 4);
        for x in &a {
            assert!(x.abs() < 1e-3, "{a:?}");
        }
        // Below the target: more thrust on every rotor; target to the front (+x): nose down,
        // i.e. more thrust at the back (rotors 2, 3) than at the front (0, 1).
        obs[pid.layout.goal_error[2]] = 0.2;
        obs[pid.layout.goal_error[0]] = 0.2;
        pid.act(&obs, &mut a);
        assert!(a.iter().all(|&x| x > 0.0), "{a:?}");
        assert!(a[2] + a[3] > a[0] + a[1], "{a:?}");
        // Target to the left (+y): tilt the thrust left, i.e. roll right side up: rotors 1, 2
        // above 0, 3.
        obs[pid.layout.goal_error[0]] = 0.0;
        obs[pid.layout.goal_error[1]] = 0.2;
        pid.act(&obs, &mut a);
        assert!(a[1] + a[2] > a[0] + a[3], "{a:?}");
    }

    #[test]
    fn the_integral_restarts_with_each_episode() {
        let c = hover();
        let mut pid = Pid::new(&c, PidGains::default()).unwrap();
        let d = pid.layout.obs_dim;
        let mut obs = vec![0.0; d];
        for i in [0, 4, 8] {
            obs[pid.layout.rotation[i]] = 1.0;
        }
        obs[pid.layout.goal_error[2]] = 0.1;
        let mut a = Vec::new();
        for _ in 0..10 {
            pid.act(&obs, &mut a);
            for (k, &i) in pid.layout.last_action.iter().enumerate() {
                obs[i] = a[k];
            }
        }
        assert!(pid.worlds[0].integral[2] > 0.0);
        for &i in &pid.layout.last_action {
            obs[i] = 0.0;
        }
        pid.act(&obs, &mut a);
        let after = pid.worlds[0].integral[2];
        assert!((after - 0.1 * pid.airframe.dt).abs() < 1e-6, "{after}");
    }

    #[test]
    fn other_worlds_are_refused_in_one_line() {
        for name in ["landing2d", "targets2d", "waypoints3d"] {
            let c = config(&format!("[env]\nname = \"{name}\"\n"), &[]);
            let e = Pid::new(&c, PidGains::default()).unwrap_err().to_string();
            assert!(e.contains("--controller pid") && e.contains(name), "{e}");
            assert_eq!(e.lines().count(), 1);
        }
    }

    #[test]
    fn it_reads_the_observation_by_name() {
        let c = config(
            "[env]\nname = \"mission3d\"\n",
            &["quad3d.action_history=8"],
        );
        let pid = Pid::new(&c, PidGains::default()).unwrap();
        assert_eq!(pid.layout.last_action, [18, 19, 20, 21]);
        assert_eq!(pid.layout.obs_dim, crate::worlds::make_world(&c).obs_dim());
    }

    /// The report of `episodes` held-out episodes (seed 3) of `c` flown by the PID.
    fn pid_report(c: &Config, episodes: usize) -> crate::eval::EvalReport {
        let opts = EvalOptions {
            episodes,
            seed: 3,
            ..EvalOptions::default()
        };
        let mut act = Pid::new(c, PidGains::default()).unwrap().into_actor();
        let results = run_episodes_with(c, &opts, &mut act).unwrap();
        summarise(&results, &opts)
    }

    /// Mean success of 32 held-out hover3d episodes flown by the PID under `sets`.
    fn hover_success(sets: &[&str]) -> f64 {
        let c = config("[env]\nname = \"hover3d\"\n", sets);
        pid_report(&c, 32).success_rate
    }

    #[test]
    fn it_carries_a_heavy_weak_late_noisy_airframe_in_a_wind() {
        let success = hover_success(&[
            "quad3d.action_map=\"thrust_fraction\"",
            "randomize.mass=[1.2, 1.2]",
            "randomize.thrust=[0.9, 0.9]",
            "randomize.latency_steps=[1, 1]",
            "quad3d.motor_tau=0.05",
            "randomize.position_noise=[0.005, 0.005]",
            "randomize.velocity_noise=[0.01, 0.01]",
            "randomize.angular_velocity_noise=[0.05, 0.05]",
            "randomize.wind=[0.05, 0.05]",
        ]);
        assert!(success >= 0.9, "{success}");
    }

    #[test]
    fn it_hovers_the_nominal_hover3d() {
        let report = pid_report(&hover(), 40);
        assert!(report.success_rate >= 0.9, "{report:?}");
    }
}
