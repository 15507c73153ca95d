//! `[track3d]`: the trajectory-tracking task of the quadrotor — its reference curves, what the
//! observation sees of them, how an episode is scored. Defaults are named here.

use super::{ActionMapKind, Checker, Quad3dConfig};
use serde::{Deserialize, Serialize};

/// The shape of a `track3d` reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryShape {
    /// The lemniscate of Gerono in the horizontal plane: x = A·sin(ωt), y = (A/2)·sin(2ωt),
    /// the figure-eight SimpleFlight tracks ("What Matters in Learning a Zero-Shot Sim-to-Real
    /// RL Policy for Quadrotor Control").
    FigureEight,
    /// A three-dimensional Lissajous curve: x = A·sin(ωt), y = A·sin(1.5ωt), z = h + (A/4)·sin(ωt)
    /// (it closes after two periods).
    Lissajous,
    /// A smooth curve drawn per episode: on each axis a sum of sines at 1, 2 and 3 times the base
    /// frequency ω with random weights and phases, scaled so that its position stays within the
    /// amplitude on each axis (a quarter of it vertically) and its horizontal acceleration
    /// within the figure-eight's (2·A·ω²).
    Random,
}

/// One sine of a fixed shape: `share · A · sin(ratio · ω · t)` on `axis` (0 x, 1 y, 2 z), before
/// the curve's heading is applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeSine {
    /// The axis: 0 x, 1 y, 2 z.
    pub axis: usize,
    /// Amplitude as a share of `track3d.amplitude`.
    pub share: f32,
    /// Frequency as a multiple of ω.
    pub ratio: f32,
}

const FIGURE_EIGHT: [ShapeSine; 2] = [
    ShapeSine {
        axis: 0,
        share: 1.0,
        ratio: 1.0,
    },
    ShapeSine {
        axis: 1,
        share: 0.5,
        ratio: 2.0,
    },
];

const LISSAJOUS: [ShapeSine; 3] = [
    ShapeSine {
        axis: 0,
        share: 1.0,
        ratio: 1.0,
    },
    ShapeSine {
        axis: 1,
        share: 1.0,
        ratio: 1.5,
    },
    ShapeSine {
        axis: 2,
        share: 0.25,
        ratio: 1.0,
    },
];

impl TrajectoryShape {
    /// The sines a fixed shape sums (empty for `random`, whose sines are drawn per episode):
    /// the one definition the world flies and the feasibility check reads.
    pub fn sines(self) -> &'static [ShapeSine] {
        match self {
            TrajectoryShape::FigureEight => &FIGURE_EIGHT,
            TrajectoryShape::Lissajous => &LISSAJOUS,
            TrajectoryShape::Random => &[],
        }
    }

    /// After how many base periods the curve closes (the Lissajous curve's 1 : 1.5 needs two).
    pub fn closes_after(self) -> f32 {
        match self {
            TrajectoryShape::Lissajous => 2.0,
            _ => 1.0,
        }
    }

    /// The name configs use.
    pub fn as_str(self) -> &'static str {
        match self {
            TrajectoryShape::FigureEight => "figure_eight",
            TrajectoryShape::Lissajous => "lissajous",
            TrajectoryShape::Random => "random",
        }
    }
}

/// `[track3d]`: follow a moving reference r(t) with the `[quad3d]` airframe. The drone starts
/// on the reference's first point (± `start_jitter`), moving with it
/// (`flying_start`); the observation's goal error is
/// r(t) − position, followed by the reference's velocity and `future_points` points ahead.
/// The episode is scored after `settle_s` by the position RMSE, the largest error and the mean
/// speed; it is a success (`tracked`) when it flies to the end with an RMSE ≤ `success_rmse`.
///
/// The reward is `[quad3d.reward]`'s, with the goal moving: `smoothness` pays exp(−‖v − v_ref‖²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Track3dConfig {
    /// The reference evaluated (and trained on, unless `train_shapes` is set).
    pub shape: TrajectoryShape,
    /// Period of the reference's base frequency, s (ω = 2π / period_s).
    pub period_s: f32,
    /// Horizontal amplitude A, m.
    pub amplitude: f32,
    /// Height of the reference's centre, m.
    pub height: f32,
    /// Draw each episode's start phase and the curve's heading (a rotation about z) at random,
    /// so that no two episodes fly the same path; false flies the curve from t = 0 unrotated.
    pub random_phase: bool,
    /// Training only: each training episode flies a shape drawn uniformly from this list
    /// (empty: always `shape`); evaluation always flies `shape`.
    pub train_shapes: Vec<TrajectoryShape>,
    /// Training only: each training episode draws its period from [min, max] s, its frequency
    /// 1/period uniform ([0, 0]: always `period_s`); evaluation always flies `period_s`.
    pub train_period_s: [f32; 2],
    /// Reference points ahead that the observation carries (r(t + k·future_step_s) − position,
    /// k = 1 … future_points).
    pub future_points: usize,
    /// Time between the observation's future points, s.
    pub future_step_s: f32,
    /// Episode length, s (truncation).
    pub duration_s: f32,
    /// Time after the start that the metrics leave out (the drone starts at rest), s.
    pub settle_s: f32,
    /// Position RMSE after `settle_s` at or under which an episode that flies to the end is a
    /// success, m.
    pub success_rmse: f32,
    /// Each start coordinate is jittered uniformly by ± this around the reference's first
    /// point, m.
    pub start_jitter: f32,
    /// Start as if already following the reference: moving at its velocity, the thrust axis
    /// along the acceleration it asks for; false starts at rest, level.
    pub flying_start: bool,
    /// The bounds are the reference's reach (amplitude around the centre; 0 to height + the
    /// vertical reach) widened by this margin, m; leaving them ends the episode.
    pub bounds_margin: f32,
}

impl Default for Track3dConfig {
    fn default() -> Self {
        Track3dConfig {
            shape: TrajectoryShape::FigureEight,
            period_s: 5.5,
            amplitude: 1.0,
            height: 1.0,
            random_phase: true,
            train_shapes: Vec::new(),
            train_period_s: [0.0, 0.0],
            future_points: 3,
            future_step_s: 0.2,
            duration_s: 16.0,
            settle_s: 1.0,
            success_rmse: 0.1,
            start_jitter: 0.05,
            flying_start: true,
            bounds_margin: 1.0,
        }
    }
}

/// The most future points an observation may carry.
pub const MAX_FUTURE_POINTS: usize = 16;

/// Share of the airframe's thrust a reference may ask for: the rest is left to the attitude
/// control.
pub const THRUST_SHARE: f32 = 0.9;

impl Track3dConfig {
    /// The largest acceleration of `shape` at `period_s`, m/s², as its horizontal and vertical
    /// parts: sampled over the closed curve for the fixed shapes, the bound its scaling
    /// guarantees for the random one.
    pub fn peak_acceleration(&self, shape: TrajectoryShape, period_s: f32) -> (f32, f32) {
        let w = std::f32::consts::TAU / period_s;
        let a = self.amplitude;
        if shape == TrajectoryShape::Random {
            return (
                2.0 * a * w * w,
                RANDOM_VERTICAL_SHARE * std::f32::consts::SQRT_2 * a * w * w,
            );
        }
        let sines = shape.sines();
        // The acceleration of share·A·sin(ratio·θ) is −share·A·ω²·ratio²·sin(ratio·θ).
        let scale = |s: &ShapeSine| s.share * a * w * w * s.ratio * s.ratio;
        let samples = (2000.0 * shape.closes_after()) as usize;
        let horizontal = (0..samples)
            .map(|k| {
                let theta = k as f32 / 2000.0 * std::f32::consts::TAU;
                let mut h = [0.0f32; 2];
                for s in sines.iter().filter(|s| s.axis < 2) {
                    h[s.axis] += scale(s) * (s.ratio * theta).sin();
                }
                h[0].hypot(h[1])
            })
            .fold(0.0, f32::max);
        let vertical = sines.iter().filter(|s| s.axis == 2).map(scale).sum();
        (horizontal, vertical)
    }

    /// The shortest period any episode may fly: `period_s`, or the training range's lower end.
    fn shortest_period(&self) -> f32 {
        if self.train_period_s == [0.0, 0.0] {
            self.period_s
        } else {
            self.period_s.min(self.train_period_s[0])
        }
    }

    /// Checks the `[track3d]` ranges into `c`; `flown` (the run's world is `track3d`) adds the
    /// check that the airframe `quad` can fly the reference.
    pub(super) fn validate(&self, c: &mut Checker, quad: &Quad3dConfig, flown: bool) {
        c.positive("track3d.period_s", self.period_s as f64);
        c.positive("track3d.amplitude", self.amplitude as f64);
        c.positive("track3d.height", self.height as f64);
        let [lo, hi] = self.train_period_s;
        c.check(
            [lo, hi] == [0.0, 0.0] || (lo > 0.0 && lo <= hi && hi.is_finite()),
            "track3d.train_period_s",
            || format!("expected [0, 0] (off) or [min, max] with 0 < min <= max, got [{lo}, {hi}]"),
        );
        c.check(
            self.future_points <= MAX_FUTURE_POINTS,
            "track3d.future_points",
            || {
                format!(
                    "expected an integer in [0, {MAX_FUTURE_POINTS}], got {}",
                    self.future_points
                )
            },
        );
        c.positive("track3d.future_step_s", self.future_step_s as f64);
        c.positive("track3d.duration_s", self.duration_s as f64);
        c.non_negative("track3d.settle_s", self.settle_s as f64);
        c.check(self.settle_s < self.duration_s, "track3d.settle_s", || {
            format!(
                "expected less than track3d.duration_s ({} s), got {}",
                self.duration_s, self.settle_s
            )
        });
        c.positive("track3d.success_rmse", self.success_rmse as f64);
        c.non_negative("track3d.start_jitter", self.start_jitter as f64);
        c.positive("track3d.bounds_margin", self.bounds_margin as f64);
        let vertical_reach = self.vertical_reach();
        c.check(
            !flown || self.height - vertical_reach > quad.body_half[2],
            "track3d.height",
            || {
                format!(
                    "the reference dips {vertical_reach} m below its centre, so a height of {} m \
                     puts it into the ground; expected a height above {} m",
                    self.height,
                    vertical_reach + quad.body_half[2]
                )
            },
        );
        if flown && self.period_s > 0.0 && self.amplitude > 0.0 {
            let available = available_thrust(quad);
            let period = self.shortest_period();
            let shapes: Vec<TrajectoryShape> = std::iter::once(self.shape)
                .chain(self.train_shapes.iter().copied())
                .collect();
            for shape in shapes {
                let (h, v) = self.peak_acceleration(shape, period);
                let g = quad.gravity.max(1e-6);
                let needed = (h * h + (g + v) * (g + v)).sqrt() / g;
                c.check(
                    needed <= THRUST_SHARE * available,
                    "track3d.period_s",
                    || {
                        format!(
                            "a {} of amplitude {} m with a period of {period} s is faster than \
                             the airframe can fly: it needs up to {needed:.2}× its weight in \
                             thrust, and the airframe gives {available:.2}× \
                             (quad3d.motor_range, quad3d.thrust_to_weight), of which {:.0}% is \
                             left to the reference; expected a longer period or a smaller \
                             amplitude",
                            shape.as_str(),
                            self.amplitude,
                            THRUST_SHARE * 100.0
                        )
                    },
                );
            }
        }
    }

    /// How far below (and above) its centre the reference may go, m.
    pub fn vertical_reach(&self) -> f32 {
        std::iter::once(&self.shape)
            .chain(&self.train_shapes)
            .map(|&shape| match shape {
                TrajectoryShape::Random => RANDOM_VERTICAL_SHARE * self.amplitude,
                _ => {
                    let shares = shape.sines().iter().filter(|s| s.axis == 2);
                    shares.map(|s| s.share).sum::<f32>() * self.amplitude
                }
            })
            .fold(0.0, f32::max)
    }
}

/// The random shape's vertical amplitude and acceleration bound, as a share of the horizontal.
pub const RANDOM_VERTICAL_SHARE: f32 = 0.25;

/// The most thrust the airframe `quad` gives, as a multiple of its weight: all four rotors at
/// the top of what the command map reaches.
pub fn available_thrust(quad: &Quad3dConfig) -> f32 {
    match quad.action_map {
        ActionMapKind::RpmAroundHover => {
            let top = 1.0 + quad.motor_range;
            (top * top).min(quad.thrust_to_weight)
        }
        ActionMapKind::ThrustFraction => quad.thrust_to_weight,
    }
}
