//! `[delivery3d]`: the whole delivery of the quadrotor — take off from a start pad, fly past an
//! obstacle layout drawn per episode, land on a destination pad. Defaults are named here.

use super::{Checker, Obstacle};
use serde::{Deserialize, Serialize};

/// `[delivery3d]`: one episode is one delivery with the `[quad3d]` airframe. The drone starts at
/// rest on the start pad at the origin; the destination pad lies `pad_distance` away at a random
/// bearing; `obstacle_count` obstacles (boxes, balls, pillars, capsules) stand between them, drawn
/// per episode from its seed, redrawn until a path with `path_clearance` exists. The goal moves
/// from `cruise_height` above the start pad to `cruise_height` above the destination pad, then
/// down onto it. A touchdown within `touchdown_radius` of the pad's centre, no faster than
/// `max_vertical_speed` and `max_horizontal_speed` and tilted no more than `max_tilt_deg`,
/// followed by `hold_s` on the pad, is a delivery.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Delivery3dConfig {
    /// Distance from the start pad to the destination pad, [min, max] m.
    pub pad_distance: [f32; 2],
    /// Radius of the pads as drawn, m.
    pub pad_radius: f32,
    /// A touchdown counts on the pad within this horizontal distance of its centre, m.
    pub touchdown_radius: f32,
    /// Largest vertical speed at touchdown, m/s.
    pub max_vertical_speed: f32,
    /// Largest horizontal speed at touchdown, m/s.
    pub max_horizontal_speed: f32,
    /// Largest tilt at touchdown, degrees.
    pub max_tilt_deg: f32,
    /// Time to stay on the pad after the touchdown, s.
    pub hold_s: f32,
    /// Height of the cruise waypoints above the pads, m.
    pub cruise_height: f32,
    /// The descent starts once the drone is within this horizontal distance of the
    /// destination pad's centre, at any height from `switch_floor` up (the cruise point above
    /// the pad is a column, so the policy cannot settle into hovering just above or below it), m.
    pub switch_radius: f32,
    /// The lowest height above the destination pad at which the descent can start, m (0: any
    /// height). Below it the drone must climb back first, so descending early, before it is
    /// over the pad, buys no time.
    pub switch_floor: f32,
    /// The take-off waypoint above the start pad counts as reached within this distance, m.
    /// The climb need not be precise: within 0.1 m, PPO settled on some seeds into hovering
    /// 0.4 m short of it.
    pub takeoff_radius: f32,
    /// Ends a delivery that has not taken off — reached the take-off waypoint or half the
    /// cruise height — this long after its start, as a `timeout`, s (0 = never). Resting on the
    /// start pad then stops paying the reward it earns there (about 1 a step), so a policy
    /// cannot settle into it while a wide motor range or a latency makes the climb risky.
    pub takeoff_within_s: f32,
    /// Training only: an episode ends as `collided` once the drone's bounding sphere (the
    /// half-diagonal of `quad3d.body_half`) comes within this distance of an obstacle, as if
    /// every obstacle were this much larger, m (0 = real contacts only). The policy learns to
    /// keep this margin; held-out evaluation judges real contacts alone.
    pub train_margin: f32,
    /// The last goal lies this far below the pad's surface, so that the reward keeps growing
    /// until the touchdown, m.
    pub landing_depth: f32,
    /// Paid once on a delivery, besides the rest of the episode at the full rate.
    pub delivered_bonus: f32,
    /// Discount of the rest of the episode paid on a delivery: the lump is the full rate
    /// summed over the remaining steps, step k weighted by `rest_discount`^k. At 1 (the default)
    /// it is the full rate times the remaining steps, so with a training discount γ < 1 every
    /// step sooner is worth more than the step itself; at γ it is what staying at the full rate
    /// to the end would have earned, and arriving sooner pays only the flight's shortfall from
    /// the full rate.
    pub rest_discount: f32,
    /// Weight of the reward's `landing` term. Once the goal is the touchdown it pays
    /// exp(−(d/touchdown_radius)²)·f(s) per step, d the horizontal distance from the pad's
    /// centre and s the descent speed over `landing_speed`: f = s up to 1 (nothing for
    /// hovering), exp(−(s − 1)²) beyond. That is a slow descent centred on the pad, which noisy
    /// exploration does not find by itself. On the pad after a gentle touchdown f = 1.
    pub landing_reward: f32,
    /// The descent speed the `landing` term pays most for, m/s.
    pub landing_speed: f32,
    /// Number of obstacles per episode, [min, max].
    pub obstacle_count: [usize; 2],
    /// Size of an obstacle (radius, or half-width of a box), [min, max] m.
    pub obstacle_size: [f32; 2],
    /// Obstacles stand within this distance either side of the line between the pads, m.
    pub corridor: f32,
    /// No obstacle comes within this horizontal distance of either pad's centre, m.
    pub pad_clearance: f32,
    /// A path keeping this distance from every obstacle must join the two cruise points, m.
    pub path_clearance: f32,
    /// Extra fixed obstacles, in every episode (`[[delivery3d.obstacles]]`, as in
    /// `[[quad3d.navigate.obstacles]]`).
    pub obstacles: Vec<Obstacle>,
    /// Training curriculum: this fraction of training episodes starts at rest part-way through
    /// the delivery, in one of its three phases drawn with `air_start_weights`: above the start
    /// pad (z ∈ [0.25, 2] m), on the way (within 0.3 m of the cruise line), or
    /// `landing_start_height` above the destination pad, each with its goal. Evaluation always
    /// starts on the start pad.
    pub air_start_fraction: f32,
    /// Relative weights of the three phases an air start begins in: [take-off, way, landing].
    pub air_start_weights: [f32; 3],
    /// A landing-phase start's height above resting on the destination pad, [min, max] m,
    /// drawn uniformly. Starts within 0.05 m of the pad lie within 0.35 × `touchdown_radius` of
    /// its centre (0 starts at rest on it), higher ones within 0.2 m.
    pub landing_start_height: [f32; 2],
    /// Express the observation in the route's frame: its x axis points from the start pad
    /// towards the destination pad (the episode's bearing, fixed for the episode), so every
    /// delivery looks alike to the policy, and the horizontal rays turn with it (the first
    /// points along the route). Off, the observation's axes are the world's.
    pub route_frame: bool,
    /// Caps the goal error the policy observes at this length, m (its direction kept; 0 = off):
    /// a goal metres away looks like one this far ahead, a carrot along the way, so the policy
    /// is not asked for the tilt a faraway goal would draw. The reward still measures the true
    /// goal.
    pub goal_lookahead: f32,
    /// Episode length, s (truncation).
    pub duration_s: f32,
    /// The bounds reach the farthest pad distance plus this margin around the origin (up to 3 m
    /// high), m.
    pub bounds_margin: f32,
}

impl Default for Delivery3dConfig {
    fn default() -> Self {
        Delivery3dConfig {
            pad_distance: [2.0, 5.0],
            pad_radius: 0.2,
            touchdown_radius: 0.1,
            max_vertical_speed: 0.3,
            max_horizontal_speed: 0.2,
            max_tilt_deg: 10.0,
            hold_s: 0.5,
            cruise_height: 1.0,
            switch_radius: 0.2,
            switch_floor: 0.0,
            takeoff_radius: 0.3,
            takeoff_within_s: 0.0,
            train_margin: 0.0,
            landing_depth: 0.1,
            delivered_bonus: 100.0,
            rest_discount: 1.0,
            landing_reward: 3.0,
            landing_speed: 0.15,
            obstacle_count: [2, 5],
            obstacle_size: [0.1, 0.3],
            corridor: 0.8,
            pad_clearance: 0.5,
            path_clearance: 0.2,
            obstacles: Vec::new(),
            air_start_fraction: 0.0,
            air_start_weights: [1.0, 1.0, 1.0],
            landing_start_height: [0.2, 1.2],
            route_frame: false,
            goal_lookahead: 0.0,
            duration_s: 25.0,
            bounds_margin: 1.0,
        }
    }
}

/// Draws of a layout before the config is refused as having no clear path.
pub const LAYOUT_DRAWS: usize = 100;

impl Delivery3dConfig {
    /// Checks the `[delivery3d]` ranges into `c`. The checks that draw layouts (fixed obstacles
    /// clear of the start pad, a clear path within [`LAYOUT_DRAWS`] draws) need the worlds:
    /// `crate::memory` runs them with the other world checks.
    pub(super) fn validate(&self, c: &mut Checker) {
        positive_range(c, "delivery3d.pad_distance", self.pad_distance);
        c.positive("delivery3d.pad_radius", self.pad_radius as f64);
        c.positive("delivery3d.touchdown_radius", self.touchdown_radius as f64);
        c.positive(
            "delivery3d.max_vertical_speed",
            self.max_vertical_speed as f64,
        );
        c.positive(
            "delivery3d.max_horizontal_speed",
            self.max_horizontal_speed as f64,
        );
        c.positive("delivery3d.max_tilt_deg", self.max_tilt_deg as f64);
        c.non_negative("delivery3d.hold_s", self.hold_s as f64);
        c.positive("delivery3d.cruise_height", self.cruise_height as f64);
        c.positive("delivery3d.switch_radius", self.switch_radius as f64);
        c.check(
            (0.0..=self.cruise_height).contains(&self.switch_floor),
            "delivery3d.switch_floor",
            || {
                format!(
                    "expected 0 to delivery3d.cruise_height ({} m), got {}",
                    self.cruise_height, self.switch_floor
                )
            },
        );
        c.positive("delivery3d.takeoff_radius", self.takeoff_radius as f64);
        c.check(
            (0.0..=self.duration_s).contains(&self.takeoff_within_s),
            "delivery3d.takeoff_within_s",
            || {
                format!(
                    "expected 0 (off) to delivery3d.duration_s ({} s), got {}",
                    self.duration_s, self.takeoff_within_s
                )
            },
        );
        c.check(
            (0.0..=1.0).contains(&self.train_margin),
            "delivery3d.train_margin",
            || format!("expected 0 (off) to 1 m, got {}", self.train_margin),
        );
        c.non_negative("delivery3d.landing_depth", self.landing_depth as f64);
        c.non_negative("delivery3d.delivered_bonus", self.delivered_bonus as f64);
        c.unit("delivery3d.rest_discount", self.rest_discount as f64);
        c.non_negative("delivery3d.landing_reward", self.landing_reward as f64);
        c.positive("delivery3d.landing_speed", self.landing_speed as f64);
        let [n0, n1] = self.obstacle_count;
        c.check(n0 <= n1 && n1 <= 64, "delivery3d.obstacle_count", || {
            format!("expected [min, max] with min <= max <= 64, got [{n0}, {n1}]")
        });
        positive_range(c, "delivery3d.obstacle_size", self.obstacle_size);
        c.non_negative("delivery3d.corridor", self.corridor as f64);
        c.non_negative("delivery3d.pad_clearance", self.pad_clearance as f64);
        c.positive("delivery3d.path_clearance", self.path_clearance as f64);
        c.unit(
            "delivery3d.air_start_fraction",
            self.air_start_fraction as f64,
        );
        let w = self.air_start_weights;
        c.check(
            w.iter().all(|x| x.is_finite() && *x >= 0.0) && w.iter().sum::<f32>() > 0.0,
            "delivery3d.air_start_weights",
            || format!("expected three weights >= 0, not all 0, got {w:?}"),
        );
        let [h0, h1] = self.landing_start_height;
        c.check(
            h0 >= 0.0 && h0 <= h1 && h1.is_finite(),
            "delivery3d.landing_start_height",
            || format!("expected [min, max] with 0 <= min <= max, got [{h0}, {h1}]"),
        );
        c.positive("delivery3d.duration_s", self.duration_s as f64);
        c.non_negative("delivery3d.goal_lookahead", self.goal_lookahead as f64);
        c.positive("delivery3d.bounds_margin", self.bounds_margin as f64);
        for (i, o) in self.obstacles.iter().enumerate() {
            c.check(
                o.sizes().iter().all(|&s| s > 0.0),
                "delivery3d.obstacles",
                || format!("expected positive sizes, obstacle {i} has {:?}", o.sizes()),
            );
        }
    }
}

/// Checks that `[lo, hi]` of `key` is a finite range with 0 < lo <= hi.
fn positive_range(c: &mut Checker, key: &str, [lo, hi]: [f32; 2]) {
    c.check(lo > 0.0 && lo <= hi && hi.is_finite(), key, || {
        format!("expected [min, max] with 0 < min <= max, got [{lo}, {hi}]")
    });
}
