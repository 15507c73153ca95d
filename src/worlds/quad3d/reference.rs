//! Reference trajectories of `track3d`: smooth closed-form curves r(t) (position, velocity and
//! acceleration exact), each a sum of sines per axis, drawn per episode from its seed.

use crate::config::{Track3dConfig, TrajectoryShape, RANDOM_VERTICAL_SHARE};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::Vector;
use std::f32::consts::TAU;

/// One sine of a reference: `amplitude · sin(ratio · ω · t + phase)` on `axis` (0 x, 1 y, 2 z,
/// before the curve's heading is applied).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sine {
    axis: usize,
    amplitude: f32,
    ratio: f32,
    phase: f32,
}

/// A reference trajectory r(t) for t ≥ 0 (s): centre + heading rotation of a sum of sines.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    shape: TrajectoryShape,
    centre: Vector,
    /// Base angular frequency, rad/s.
    omega: f32,
    /// Time offset: the episode starts at this point of the curve, s.
    t0: f32,
    /// cos and sin of the heading (rotation about z).
    heading: (f32, f32),
    sines: Vec<Sine>,
}

impl Reference {
    /// The reference of one episode under `cfg`, drawn from `rng`: its shape (from
    /// `train_shapes` when set, else `shape`), period (from `train_period_s` when set, its
    /// frequency uniform, else `period_s`), start phase and heading (when `random_phase`), and for the random shape its
    /// weights and phases.
    pub fn draw(cfg: &Track3dConfig, rng: &mut ChaCha8Rng) -> Reference {
        let shape = if cfg.train_shapes.is_empty() {
            cfg.shape
        } else {
            cfg.train_shapes[rng.random_range(0..cfg.train_shapes.len())]
        };
        let period = match cfg.train_period_s {
            [0.0, 0.0] => cfg.period_s,
            // The frequency is uniform, so the short periods (the hard ones) come up more often
            // than a uniform period would draw them.
            [lo, hi] if lo < hi => 1.0 / rng.random_range(1.0 / hi..=1.0 / lo),
            [lo, _] => lo,
        };
        let a = cfg.amplitude;
        let sines = match shape {
            TrajectoryShape::Random => {
                let mut sines = random_axis(rng, 0, &[1.0, 2.0, 3.0], a);
                sines.extend(random_axis(rng, 1, &[1.0, 2.0, 3.0], a));
                sines.extend(random_axis(rng, 2, &[1.0, 2.0], RANDOM_VERTICAL_SHARE * a));
                sines
            }
            fixed => fixed
                .sines()
                .iter()
                .map(|s| Sine {
                    axis: s.axis,
                    amplitude: s.share * a,
                    ratio: s.ratio,
                    phase: 0.0,
                })
                .collect(),
        };
        let closes_after = shape.closes_after() * period;
        let (t0, heading) = if cfg.random_phase {
            let t0 = rng.random_range(0.0..closes_after);
            let yaw: f32 = rng.random_range(0.0..TAU);
            (t0, (yaw.cos(), yaw.sin()))
        } else {
            (0.0, (1.0, 0.0))
        };
        Reference {
            shape,
            centre: Vector::new(0.0, 0.0, cfg.height),
            omega: TAU / period,
            t0,
            heading,
            sines,
        }
    }

    /// The curve's shape.
    pub fn shape(&self) -> TrajectoryShape {
        self.shape
    }

    /// The period of the base frequency, s.
    pub fn period(&self) -> f32 {
        TAU / self.omega
    }

    /// The sum of sines, differentiated `order` times (0 position, 1 velocity, 2 acceleration),
    /// at episode time `t`, before the heading and centre.
    fn local(&self, t: f32, order: u8) -> Vector {
        let mut v = [0.0f32; 3];
        let t = t + self.t0;
        for s in &self.sines {
            let w = s.ratio * self.omega;
            let arg = w * t + s.phase;
            v[s.axis] += s.amplitude
                * match order {
                    0 => arg.sin(),
                    1 => w * arg.cos(),
                    _ => -w * w * arg.sin(),
                };
        }
        Vector::new(v[0], v[1], v[2])
    }

    fn rotate(&self, v: Vector) -> Vector {
        let (c, s) = self.heading;
        Vector::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// r(t), m.
    pub fn position(&self, t: f32) -> Vector {
        self.centre + self.rotate(self.local(t, 0))
    }

    /// ṙ(t), m/s.
    pub fn velocity(&self, t: f32) -> Vector {
        self.rotate(self.local(t, 1))
    }

    /// r̈(t), m/s².
    pub fn acceleration(&self, t: f32) -> Vector {
        self.rotate(self.local(t, 2))
    }
}

/// The sines of one axis of the random shape: ratios `ratios`, weights drawn in [0.2, 1] over
/// ratio², random phases, scaled so that the position stays within `reach` and the acceleration
/// within √2·reach·ω² (so that on the two horizontal axes together it stays within the
/// figure-eight's 2·A·ω²).
fn random_axis(rng: &mut ChaCha8Rng, axis: usize, ratios: &[f32], reach: f32) -> Vec<Sine> {
    let mut sines: Vec<Sine> = ratios
        .iter()
        .map(|&ratio| Sine {
            axis,
            amplitude: rng.random_range(0.2f32..=1.0) / (ratio * ratio),
            ratio,
            phase: rng.random_range(0.0..TAU),
        })
        .collect();
    let reach_sum: f32 = sines.iter().map(|s| s.amplitude).sum();
    let accel_sum: f32 = sines.iter().map(|s| s.amplitude * s.ratio * s.ratio).sum();
    let scale = (reach / reach_sum).min(std::f32::consts::SQRT_2 * reach / accel_sum);
    for s in &mut sines {
        s.amplitude *= scale;
    }
    sines
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn cfg(shape: TrajectoryShape, random_phase: bool) -> Track3dConfig {
        Track3dConfig {
            shape,
            random_phase,
            ..Track3dConfig::default()
        }
    }

    #[test]
    fn the_figure_eight_is_the_lemniscate_of_gerono() {
        let c = cfg(TrajectoryShape::FigureEight, false);
        let r = Reference::draw(&c, &mut ChaCha8Rng::seed_from_u64(0));
        let w = TAU / c.period_s;
        for k in 0..50 {
            let t = k as f32 * 0.13;
            let p = r.position(t);
            assert!((p.x - (w * t).sin()).abs() < 1e-5);
            assert!((p.y - 0.5 * (2.0 * w * t).sin()).abs() < 1e-5);
            assert!((p.z - 1.0).abs() < 1e-6);
        }
        // It closes after one period.
        assert!((r.position(c.period_s) - r.position(0.0)).length() < 1e-4);
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives() {
        for shape in [
            TrajectoryShape::FigureEight,
            TrajectoryShape::Lissajous,
            TrajectoryShape::Random,
        ] {
            let r = Reference::draw(&cfg(shape, true), &mut ChaCha8Rng::seed_from_u64(7));
            let h = 1e-3;
            for k in 0..20 {
                let t = 0.5 + k as f32 * 0.37;
                let v = (r.position(t + h) - r.position(t - h)) / (2.0 * h);
                let a = (r.velocity(t + h) - r.velocity(t - h)) / (2.0 * h);
                assert!((v - r.velocity(t)).length() < 2e-2, "{shape:?} v at {t}");
                assert!(
                    (a - r.acceleration(t)).length() < 5e-2,
                    "{shape:?} a at {t}"
                );
            }
        }
    }

    #[test]
    fn random_curves_stay_within_their_bounds_and_differ_by_seed() {
        let c = cfg(TrajectoryShape::Random, true);
        let (h, v) = c.peak_acceleration(TrajectoryShape::Random, c.period_s);
        let a = Reference::draw(&c, &mut ChaCha8Rng::seed_from_u64(1));
        let b = Reference::draw(&c, &mut ChaCha8Rng::seed_from_u64(2));
        assert_ne!(a.position(3.0), b.position(3.0));
        for k in 0..2000 {
            let t = k as f32 * 0.01;
            let p = a.position(t);
            assert!(p.x.hypot(p.y) <= c.amplitude * std::f32::consts::SQRT_2 + 1e-4);
            let acc = a.acceleration(t);
            assert!(acc.x.hypot(acc.y) <= h + 1e-3 && acc.z.abs() <= v + 1e-3);
        }
    }
}
