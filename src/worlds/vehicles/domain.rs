//! Domain randomisation of the 3D worlds (`[randomize]`): what one episode draws about the
//! airframe it flies ([`AirframeScales`]), the action latency ([`ActionDelay`]), the sensor noise
//! ([`SensorNoise`]) and the wind ([`Disturbance`]); [`EpisodeDomain`] is what a world keeps of
//! it from reset to reset.
//!
//! Every draw comes from generators seeded by the episode's seed (one stream per concern, each
//! salted differently), so an episode replays exactly from its seed and its actions — which is
//! how a run resumes. With the section at its defaults nothing is drawn and nothing is added:
//! the worlds fly the nominal airframe bit for bit as before.
//!
//! The airframe scales change the *true* vehicle (the body's mass and inertia, the rotors'
//! constants and top speed, the motors' lag) while the command map keeps the nominal constants,
//! as a controller tuned for the nominal airframe would.

use crate::config::RandomizeConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rapier3d::prelude::*;
use std::collections::VecDeque;

/// Mixed into an episode's seed to seed the draw of its perturbation.
const DRAW_SALT: u64 = 0xD0_3A14_0000_0001;
/// Mixed into an episode's seed to seed its sensor noise.
const NOISE_SALT: u64 = 0xD0_3A14_0000_0002;
/// Mixed into an episode's seed to seed its gusts.
const GUST_SALT: u64 = 0xD0_3A14_0000_0003;

/// Multipliers of the true airframe's constants (1 = nominal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirframeScales {
    /// Mass.
    pub mass: f32,
    /// All three principal moments of inertia.
    pub inertia: f32,
    /// Each rotor's thrust constant, in motor order (the shared scale times the rotor's own
    /// asymmetry); vehicles with fewer rotors use the first ones.
    pub thrust: [f32; 4],
    /// The yaw-torque constant.
    pub torque: f32,
    /// The motors' top speed², i.e. the thrust-to-weight ratio.
    pub thrust_to_weight: f32,
    /// The motor time constant.
    pub motor_tau: f32,
}

impl AirframeScales {
    /// The true motors' top speed for a nominal top speed `nominal_max` (scaled by √ of the
    /// thrust-to-weight scale; exactly `nominal_max` when it is 1).
    pub fn top_speed(&self, nominal_max: f32) -> f32 {
        if self.thrust_to_weight == 1.0 {
            nominal_max
        } else {
            nominal_max * self.thrust_to_weight.sqrt()
        }
    }

    /// The nominal airframe.
    pub const NOMINAL: AirframeScales = AirframeScales {
        mass: 1.0,
        inertia: 1.0,
        thrust: [1.0; 4],
        torque: 1.0,
        thrust_to_weight: 1.0,
        motor_tau: 1.0,
    };
}

/// Standard deviations of the sensor noise of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseLevels {
    /// Position, m.
    pub position: f32,
    /// Velocity, m/s.
    pub velocity: f32,
    /// Body angular velocity, rad/s.
    pub angular_velocity: f32,
    /// Attitude, rad (a small rotation about each body axis).
    pub attitude: f32,
}

/// What one episode draws: the airframe, the latency, the noise levels and the wind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation {
    /// The true airframe.
    pub airframe: AirframeScales,
    /// Action latency, control steps.
    pub latency: u32,
    /// Sensor noise.
    pub noise: NoiseLevels,
    /// Steady wind force, world frame, fraction of the nominal weight per axis.
    pub wind: [f32; 3],
    /// Standard deviation of the gusts per world axis, fraction of the nominal weight.
    pub gust: f32,
    /// Correlation time of the gusts, s.
    pub gust_time_s: f32,
}

impl Perturbation {
    /// No perturbation at all.
    pub const NOMINAL: Perturbation = Perturbation {
        airframe: AirframeScales::NOMINAL,
        latency: 0,
        noise: NoiseLevels {
            position: 0.0,
            velocity: 0.0,
            angular_velocity: 0.0,
            attitude: 0.0,
        },
        wind: [0.0; 3],
        gust: 0.0,
        gust_time_s: 0.5,
    };

    /// The perturbation of the episode reset from `seed` under `cfg` (nominal when the section
    /// is off, drawing nothing).
    pub fn draw(cfg: &RandomizeConfig, seed: u64) -> Perturbation {
        if !cfg.enabled() {
            return Perturbation::NOMINAL;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ DRAW_SALT);
        let mut u = |[lo, hi]: [f32; 2]| {
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        };
        let thrust = u(cfg.thrust);
        let asymmetry = u(cfg.rotor_asymmetry);
        let mut rotor = [0.0f32; 4];
        for r in rotor.iter_mut() {
            *r = thrust * u([1.0 - asymmetry, 1.0 + asymmetry]);
        }
        let airframe = AirframeScales {
            mass: u(cfg.mass),
            inertia: u(cfg.inertia),
            thrust: rotor,
            torque: u(cfg.torque),
            thrust_to_weight: u(cfg.thrust_to_weight),
            motor_tau: u(cfg.motor_tau),
        };
        let wind = u(cfg.wind);
        let heading = u([0.0, std::f32::consts::TAU]);
        let noise = NoiseLevels {
            position: u(cfg.position_noise),
            velocity: u(cfg.velocity_noise),
            angular_velocity: u(cfg.angular_velocity_noise),
            attitude: u(cfg.attitude_noise),
        };
        let gust = u(cfg.gust);
        let [lo, hi] = cfg.latency_steps;
        let latency = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        Perturbation {
            airframe,
            latency,
            noise,
            wind: [wind * heading.cos(), wind * heading.sin(), 0.0],
            gust,
            gust_time_s: cfg.gust_time_s,
        }
    }

    /// A one-line description for replays and logs ("nominal" when nothing is perturbed).
    pub fn describe(&self) -> String {
        let a = &self.airframe;
        let mut parts = Vec::new();
        let mut scale = |name: &str, v: f32| {
            if v != 1.0 {
                parts.push(format!("{name} ×{v:.2}"));
            }
        };
        scale("mass", a.mass);
        scale("inertia", a.inertia);
        let mean_thrust = a.thrust.iter().sum::<f32>() / 4.0;
        scale("thrust", mean_thrust);
        scale("torque", a.torque);
        scale("thrust-to-weight", a.thrust_to_weight);
        scale("motor τ", a.motor_tau);
        if self.latency > 0 {
            parts.push(format!("latency {} steps", self.latency));
        }
        let n = &self.noise;
        if *n != NoiseLevels::default() {
            parts.push(format!(
                "noise σ {:.1} mm, {:.1} cm/s, {:.2} rad/s, {:.2}°",
                n.position * 1e3,
                n.velocity * 1e2,
                n.angular_velocity,
                n.attitude.to_degrees()
            ));
        }
        let wind = Vector::from_array(self.wind).length();
        if wind > 0.0 {
            parts.push(format!("wind {:.1}% of weight", 100.0 * wind));
        }
        if self.gust > 0.0 {
            parts.push(format!("gusts σ {:.1}% of weight", 100.0 * self.gust));
        }
        if parts.is_empty() {
            "nominal".to_string()
        } else {
            parts.join(", ")
        }
    }
}

/// What a 3D world keeps of `[randomize]`: the section, the curriculum's strength, and the
/// current episode's seed, perturbation, delay line and sensor noise.
#[derive(Debug, Clone)]
pub struct EpisodeDomain {
    randomize: RandomizeConfig,
    strength: f32,
    seed: u64,
    perturbation: Perturbation,
    /// The current episode's action latency.
    pub delay: ActionDelay,
    /// The current episode's sensor noise.
    pub noise: SensorNoise,
}

impl EpisodeDomain {
    /// Episodes drawn under `randomize` at full strength; nominal until the first
    /// [`EpisodeDomain::draw`].
    pub fn new(randomize: RandomizeConfig) -> EpisodeDomain {
        EpisodeDomain {
            randomize,
            strength: 1.0,
            seed: 0,
            perturbation: Perturbation::NOMINAL,
            delay: ActionDelay::new(0),
            noise: SensorNoise::new(NoiseLevels::default(), 0),
        }
    }

    /// Sets how wide the ranges are for the episodes drawn from now on (the curriculum).
    pub fn set_strength(&mut self, strength: f32) {
        self.strength = strength;
    }

    /// Draws the perturbation of the episode reset from `seed`.
    pub fn draw(&mut self, seed: u64) {
        self.seed = seed;
        self.perturbation = if self.strength >= 1.0 {
            Perturbation::draw(&self.randomize, seed)
        } else {
            Perturbation::draw(&self.randomize.at_strength(self.strength), seed)
        };
    }

    /// Starts the current perturbation's episode afresh: an empty delay line and the noise
    /// stream from its start.
    pub fn restart(&mut self) {
        self.delay = ActionDelay::new(self.perturbation.latency);
        self.noise = SensorNoise::new(self.perturbation.noise, self.seed);
    }

    /// The current episode's perturbation.
    pub fn perturbation(&self) -> &Perturbation {
        &self.perturbation
    }

    /// The seed of the current episode (which seeds its noise and gusts).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The current episode's wind on a vehicle of nominal weight `weight` N, if any.
    pub fn disturbance(&self, weight: f32) -> Option<Disturbance> {
        Disturbance::new(&self.perturbation, weight, self.seed)
    }
}

/// The action latency of one episode: the action chosen at control step t acts from step
/// t + latency; until the first one arrives the vehicle gets the all-zero action.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionDelay {
    queue: VecDeque<[f32; 4]>,
}

impl ActionDelay {
    /// A delay line of `latency` control steps, filled with zero actions.
    pub fn new(latency: u32) -> ActionDelay {
        ActionDelay {
            queue: std::iter::repeat_n([0.0; 4], latency as usize).collect(),
        }
    }

    /// Takes the action chosen now and returns the one that acts over this control step.
    pub fn pass(&mut self, action: [f32; 4]) -> [f32; 4] {
        if self.queue.is_empty() {
            return action;
        }
        self.queue.push_back(action);
        self.queue.pop_front().unwrap_or(action)
    }
}

/// The sensor noise of one episode: Gaussian, redrawn every reading.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    levels: NoiseLevels,
    rng: ChaCha8Rng,
}

impl SensorNoise {
    /// The noise of the episode reset from `seed`, at `levels`.
    pub fn new(levels: NoiseLevels, seed: u64) -> SensorNoise {
        SensorNoise {
            levels,
            rng: ChaCha8Rng::seed_from_u64(seed ^ NOISE_SALT),
        }
    }

    /// Adds noise to the 18 values of a goal-relative observation head (goal error, rotation
    /// matrix row by row, velocity, body angular velocity); nothing when the levels are zero.
    pub fn apply(&mut self, head: &mut [f32]) {
        let l = self.levels;
        if l == NoiseLevels::default() {
            return;
        }
        let mut n = |sigma: f32| -> f32 {
            if sigma > 0.0 {
                let z: f32 = StandardNormal.sample(&mut self.rng);
                sigma * z
            } else {
                0.0
            }
        };
        for v in &mut head[0..3] {
            *v -= n(l.position);
        }
        if l.attitude > 0.0 {
            let d = Vector::new(n(l.attitude), n(l.attitude), n(l.attitude));
            let err = Mat3::from_quat(Rotation::from_scaled_axis(d));
            let r = Mat3::from_cols_slice(&head[3..12]).transpose();
            let noisy = (r * err).transpose().to_cols_array();
            head[3..12].copy_from_slice(&noisy);
        }
        for v in &mut head[12..15] {
            *v += n(l.velocity);
        }
        for v in &mut head[15..18] {
            *v += n(l.angular_velocity);
        }
    }
}

/// The wind of one episode: a steady force plus Ornstein–Uhlenbeck gusts, world frame.
#[derive(Debug, Clone)]
pub struct Disturbance {
    steady: Vector,
    sigma: f32,
    time_s: f32,
    gust: Vector,
    rng: ChaCha8Rng,
}

impl Disturbance {
    /// The wind of `p` on a vehicle of nominal weight `weight` N, for the episode reset from
    /// `seed`; `None` when there is none.
    pub fn new(p: &Perturbation, weight: f32, seed: u64) -> Option<Disturbance> {
        if p.wind == [0.0; 3] && p.gust == 0.0 {
            return None;
        }
        Some(Disturbance {
            steady: Vector::from_array(p.wind) * weight,
            sigma: p.gust * weight,
            time_s: p.gust_time_s,
            gust: Vector::ZERO,
            rng: ChaCha8Rng::seed_from_u64(seed ^ GUST_SALT),
        })
    }

    /// The force over the next physics step of `dt` seconds, N (the gust advanced by one step).
    pub fn force(&mut self, dt: f32) -> Vector {
        if self.sigma > 0.0 {
            let a = (-dt / self.time_s).exp();
            let b = self.sigma * (1.0 - a * a).sqrt();
            let mut z = || -> f32 { StandardNormal.sample(&mut self.rng) };
            self.gust = self.gust * a + Vector::new(z(), z(), z()) * b;
        }
        self.steady + self.gust
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_section_draws_the_nominal_airframe() {
        let p = Perturbation::draw(&RandomizeConfig::default(), 7);
        assert_eq!(p, Perturbation::NOMINAL);
        assert_eq!(p.describe(), "nominal");
        assert!(Disturbance::new(&p, 1.0, 7).is_none());
    }

    #[test]
    fn draws_stay_in_their_ranges_and_repeat_from_the_seed() {
        let cfg = RandomizeConfig {
            mass: [0.8, 1.2],
            thrust: [0.9, 1.1],
            rotor_asymmetry: [0.05, 0.05],
            latency_steps: [0, 2],
            wind: [0.05, 0.05],
            ..RandomizeConfig::default()
        };
        for seed in 0..50 {
            let p = Perturbation::draw(&cfg, seed);
            assert_eq!(p, Perturbation::draw(&cfg, seed));
            assert!((0.8..=1.2).contains(&p.airframe.mass));
            assert!(p.airframe.thrust.iter().all(|t| (0.85..=1.16).contains(t)));
            assert!(p.latency <= 2);
            let w = Vector::from_array(p.wind).length();
            assert!((w - 0.05).abs() < 1e-6, "wind {w}");
        }
        let masses: Vec<f32> = (0..50)
            .map(|s| Perturbation::draw(&cfg, s).airframe.mass)
            .collect();
        assert!(masses.iter().any(|&m| m < 0.9) && masses.iter().any(|&m| m > 1.1));
    }

    #[test]
    fn a_delay_line_holds_actions_for_its_latency() {
        let mut d = ActionDelay::new(2);
        assert_eq!(d.pass([1.0; 4]), [0.0; 4]);
        assert_eq!(d.pass([2.0; 4]), [0.0; 4]);
        assert_eq!(d.pass([3.0; 4]), [1.0; 4]);
        let mut none = ActionDelay::new(0);
        assert_eq!(none.pass([5.0; 4]), [5.0; 4]);
    }

    #[test]
    fn gusts_have_the_drawn_spread() {
        let p = Perturbation {
            gust: 0.1,
            ..Perturbation::NOMINAL
        };
        let mut d = Disturbance::new(&p, 1.0, 3).unwrap();
        let n = 20_000;
        let mean_sq = (0..n).map(|_| d.force(1.0 / 240.0).x.powi(2)).sum::<f32>() / n as f32;
        assert!(
            (mean_sq.sqrt() - 0.1).abs() < 0.03,
            "rms {}",
            mean_sq.sqrt()
        );
    }

    #[test]
    fn attitude_noise_keeps_the_rotation_a_rotation() {
        let levels = NoiseLevels {
            attitude: 0.05,
            ..NoiseLevels::default()
        };
        let mut noise = SensorNoise::new(levels, 1);
        let mut head = [0.0f32; 18];
        head[3..12].copy_from_slice(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        noise.apply(&mut head);
        let r = Mat3::from_cols_slice(&head[3..12]);
        assert!((r.determinant() - 1.0).abs() < 1e-4);
        assert!(head[3] < 1.0 && head[3] > 0.99);
    }
}
