//! `[randomize]`: the airframe, actuator, sensor and wind randomisation of the 3D worlds
//! (domain randomisation). Defaults are named here; every default is "off", so a config that
//! leaves the section out flies the nominal airframe exactly as before.

use super::{Checker, EnvName};
use serde::{Deserialize, Serialize};

/// The most control steps of action latency `[randomize].latency_steps` may ask for.
pub const MAX_LATENCY_STEPS: u32 = 64;

/// `[randomize]`: what each episode of a 3D world (`hover3d`, `navigate3d`, `mission3d`,
/// `waypoints3d` with either vehicle) draws about the airframe it flies and the world around it.
/// Every entry is a range `[min, max]`, drawn uniformly once per episode from the episode's seed
/// (so runs stay reproducible and resume exactly); `[1.0, 1.0]` (scales) and `[0.0, 0.0]`
/// (everything else) are off, the defaults.
///
/// The scales multiply the true airframe's constants (those of `[quad3d]` or `[tailsitter]`)
/// while the command map keeps the nominal ones: the policy is not told the airframe, it has to
/// cope (or infer it from its action history).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomizeConfig {
    /// Mass multiplier.
    pub mass: [f32; 2],
    /// Multiplier of all three principal moments of inertia.
    pub inertia: [f32; 2],
    /// Thrust-constant (kf) multiplier, shared by the rotors.
    pub thrust: [f32; 2],
    /// Yaw-torque-constant (km) multiplier.
    pub torque: [f32; 2],
    /// Per-rotor asymmetry: each rotor's thrust constant is further multiplied by its own draw
    /// from [1 − a, 1 + a], with `a` drawn from this range.
    pub rotor_asymmetry: [f32; 2],
    /// Multiplier of the motors' top speed², i.e. of the true thrust-to-weight ratio.
    pub thrust_to_weight: [f32; 2],
    /// Multiplier of the motor time constant (`quad3d.motor_tau`; the tailsitter has none).
    pub motor_tau: [f32; 2],
    /// Action latency in whole control steps: the action chosen at step t acts from step t + k.
    pub latency_steps: [u32; 2],
    /// Standard deviation of the Gaussian noise on each position reading (hence on the goal
    /// error), m; redrawn every control step.
    pub position_noise: [f32; 2],
    /// Standard deviation of the noise on each velocity reading, m/s.
    pub velocity_noise: [f32; 2],
    /// Standard deviation of the noise on each body angular-velocity reading, rad/s.
    pub angular_velocity_noise: [f32; 2],
    /// Standard deviation of the attitude error of the rotation reading (a small random rotation
    /// about each body axis), rad.
    pub attitude_noise: [f32; 2],
    /// A steady horizontal wind force, fraction of the nominal weight, in a direction drawn
    /// uniformly per episode.
    pub wind: [f32; 2],
    /// Gusts on top of the wind: an Ornstein–Uhlenbeck force per world axis whose standard
    /// deviation (fraction of the nominal weight) is drawn from this range.
    pub gust: [f32; 2],
    /// Correlation time of the gusts, s.
    pub gust_time_s: f32,
    /// Training only: every range widens linearly from the nominal value to its full width over
    /// `ramp_steps` env steps from `ramp_start` (a curriculum; 0 = full width from the start).
    /// Evaluation always draws from the full ranges.
    pub ramp_steps: u64,
    /// Training only: env steps flown on the nominal airframe before the ramp begins (0 = the
    /// ramp starts at once). A task learned nominally first, then under the widening ranges,
    /// in one run.
    pub ramp_start: u64,
}

impl Default for RandomizeConfig {
    fn default() -> Self {
        RandomizeConfig {
            mass: [1.0, 1.0],
            inertia: [1.0, 1.0],
            thrust: [1.0, 1.0],
            torque: [1.0, 1.0],
            rotor_asymmetry: [0.0, 0.0],
            thrust_to_weight: [1.0, 1.0],
            motor_tau: [1.0, 1.0],
            latency_steps: [0, 0],
            position_noise: [0.0, 0.0],
            velocity_noise: [0.0, 0.0],
            angular_velocity_noise: [0.0, 0.0],
            attitude_noise: [0.0, 0.0],
            wind: [0.0, 0.0],
            gust: [0.0, 0.0],
            gust_time_s: 0.5,
            ramp_steps: 0,
            ramp_start: 0,
        }
    }
}

impl RandomizeConfig {
    /// Whether any entry differs from its default (off): then the worlds draw a perturbation
    /// per episode.
    pub fn enabled(&self) -> bool {
        *self != RandomizeConfig::default()
    }

    /// How wide the ranges are after `env_steps` of training: 0 (nominal) for the first
    /// `ramp_start` steps, then rising to 1 (full) over `ramp_steps`.
    pub fn strength_at(&self, env_steps: u64) -> f32 {
        let Some(into_ramp) = env_steps.checked_sub(self.ramp_start) else {
            return 0.0;
        };
        if self.ramp_steps == 0 || into_ramp >= self.ramp_steps {
            1.0
        } else {
            (into_ramp as f64 / self.ramp_steps as f64) as f32
        }
    }

    /// The section with every range narrowed towards its nominal value to `strength` (0:
    /// nominal, 1: unchanged): what an episode draws from during the ramp.
    pub fn at_strength(&self, strength: f32) -> RandomizeConfig {
        if strength >= 1.0 {
            return self.clone();
        }
        let s = strength.max(0.0);
        let scale = |[lo, hi]: [f32; 2]| [1.0 + s * (lo - 1.0), 1.0 + s * (hi - 1.0)];
        let add = |[lo, hi]: [f32; 2]| [s * lo, s * hi];
        let steps = |v: u32| (s * v as f32).round() as u32;
        RandomizeConfig {
            mass: scale(self.mass),
            inertia: scale(self.inertia),
            thrust: scale(self.thrust),
            torque: scale(self.torque),
            rotor_asymmetry: add(self.rotor_asymmetry),
            thrust_to_weight: scale(self.thrust_to_weight),
            motor_tau: scale(self.motor_tau),
            latency_steps: [steps(self.latency_steps[0]), steps(self.latency_steps[1])],
            position_noise: add(self.position_noise),
            velocity_noise: add(self.velocity_noise),
            angular_velocity_noise: add(self.angular_velocity_noise),
            attitude_noise: add(self.attitude_noise),
            wind: add(self.wind),
            gust: add(self.gust),
            gust_time_s: self.gust_time_s,
            ramp_steps: self.ramp_steps,
            ramp_start: self.ramp_start,
        }
    }

    /// Checks the ranges into `c`; `world` is the run's world, refused with a non-default
    /// section unless it is a 3D world.
    pub(super) fn validate(&self, c: &mut Checker, world: EnvName) {
        let scales = [
            ("mass", self.mass),
            ("inertia", self.inertia),
            ("thrust", self.thrust),
            ("torque", self.torque),
            ("thrust_to_weight", self.thrust_to_weight),
        ];
        for (k, [lo, hi]) in scales {
            range(c, k, lo, hi);
            c.check(lo > 0.0, &format!("randomize.{k}"), || {
                format!("expected multipliers > 0, got [{lo}, {hi}]")
            });
        }
        let non_negative = [
            ("motor_tau", self.motor_tau),
            ("position_noise", self.position_noise),
            ("velocity_noise", self.velocity_noise),
            ("angular_velocity_noise", self.angular_velocity_noise),
            ("attitude_noise", self.attitude_noise),
            ("wind", self.wind),
            ("gust", self.gust),
        ];
        for (k, [lo, hi]) in non_negative {
            range(c, k, lo, hi);
            c.check(lo >= 0.0, &format!("randomize.{k}"), || {
                format!("expected a range of numbers >= 0, got [{lo}, {hi}]")
            });
        }
        let [lo, hi] = self.rotor_asymmetry;
        range(c, "rotor_asymmetry", lo, hi);
        c.check(lo >= 0.0 && hi < 1.0, "randomize.rotor_asymmetry", || {
            format!("expected a range within [0, 1), got [{lo}, {hi}]")
        });
        let [lo, hi] = self.latency_steps;
        c.check(lo <= hi, "randomize.latency_steps", || {
            format!("expected [min, max] with min <= max, got [{lo}, {hi}]")
        });
        c.check(hi <= MAX_LATENCY_STEPS, "randomize.latency_steps", || {
            format!("{hi} control steps is over the limit of {MAX_LATENCY_STEPS}")
        });
        c.positive("randomize.gust_time_s", self.gust_time_s as f64);
        c.check(world.is_3d() || !self.enabled(), "randomize", || {
            format!(
                "randomisation applies to the 3D worlds (hover3d, navigate3d, mission3d, \
                 waypoints3d, track3d, delivery3d), not to {}",
                world.as_str()
            )
        });
    }
}

/// Checks that `[lo, hi]` of `randomize.<key>` is a finite range with `lo <= hi`.
fn range(c: &mut Checker, key: &str, lo: f32, hi: f32) {
    c.check(
        lo.is_finite() && hi.is_finite() && lo <= hi,
        &format!("randomize.{key}"),
        || format!("expected [min, max] with min <= max, got [{lo}, {hi}]"),
    );
}
