//! Replays: fly evaluation episodes again, recording what a viewer draws at every control step
//! (pose, actuator commands, fuel, targets, each named reward term, the outcome), and write one
//! self-contained HTML file that plays them — a 2D side view on a canvas for the planar worlds,
//! an orbitable three.js perspective view for the 3D ones. No network: the player, the data
//! (gzip, base64) and, for 3D, a vendored three.js build (MIT, `replay/vendor/`) are all inside
//! the file, decompressed by the browser's `DecompressionStream`.
//!
//! Size: frames are kept at about 20 per second of flight (every `stride`-th control step and
//! the last; actuator commands averaged over the steps between), each channel quantised to a fixed step (1 mm, 1e-4 of a quaternion component,
//! 0.01 of a command or reward) and delta-coded before compression. The player interpolates
//! between kept frames.

use crate::config::{Config, EnvName, LandingActions};
use crate::eval::{eval_episode_seed, ActFn};
use crate::worlds::planar::landing2d::{self, Landing2d};
use crate::worlds::planar::targets2d::Targets2d;
use crate::worlds::quad3d::Quad3d;
use crate::worlds::waypoints3d::Waypoints3d;
use crate::worlds::{clamp_action, Outcome, World};
use anyhow::{Context, Result};
use base64::Engine;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// The page: markup, style and the error hook; placeholders are filled by [`write_html`].
const TEMPLATE: &str = include_str!("replay/replay.html");
/// The player script (2D canvas and three.js views, controls, readouts, reward-term plot).
const PLAYER: &str = include_str!("replay/player.js");
/// three.js (MIT), bundled as a classic script defining `THREE`; see `replay/vendor/README.md`.
const THREE: &str = include_str!("replay/vendor/three.iife.min.js");

/// Frames kept per second of flight (at most; every control step for slower worlds).
pub const FRAMES_PER_SECOND: f32 = 20.0;

/// Quantisation step of each channel: a value v is stored as round(v · scale).
fn scale_of(channel: &str) -> f64 {
    match channel {
        "x" | "y" | "z" | "tx" | "ty" | "tz" => 1000.0,
        "qx" | "qy" | "qz" | "qw" => 10000.0,
        "ang" => 1000.0,
        "fuel" | "tg" => 1.0,
        "tilt" => 10.0,
        _ => 100.0,
    }
}

/// What a viewer draws of one control step.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    pos: [f32; 3],
    /// Planar tilt, rad (2D worlds).
    angle: f32,
    /// Orientation quaternion (x, y, z, w), body → world (3D worlds).
    quat: [f32; 4],
    speed: f32,
    tilt_deg: f32,
    act: [f32; 4],
    fuel: Option<f32>,
    target: Option<[f32; 3]>,
}

/// The worlds a replay knows how to look into, held as their concrete types so the viewer can
/// read what the `World` trait does not expose (tilt, fuel, platform, rotor layout).
enum Viewed {
    Landing(Box<Landing2d>),
    Targets(Box<Targets2d>),
    Quad(Box<Quad3d>),
    Waypoints(Box<Waypoints3d>),
}

impl Viewed {
    fn new(config: &Config) -> Viewed {
        match config.env.name {
            EnvName::Landing2d => {
                Viewed::Landing(Box::new(Landing2d::new(config.landing2d.clone())))
            }
            EnvName::Targets2d => {
                Viewed::Targets(Box::new(Targets2d::new(config.targets2d.clone())))
            }
            EnvName::Hover3d | EnvName::Navigate3d | EnvName::Mission3d => Viewed::Quad(Box::new(
                Quad3d::from_config(config).expect("a quadrotor task"),
            )),
            EnvName::Waypoints3d => Viewed::Waypoints(Box::new(Waypoints3d::new(config))),
        }
    }

    fn world(&mut self) -> &mut dyn World {
        match self {
            Viewed::Landing(w) => w.as_mut(),
            Viewed::Targets(w) => w.as_mut(),
            Viewed::Quad(w) => w.as_mut(),
            Viewed::Waypoints(w) => w.as_mut(),
        }
    }

    /// Seconds per control step.
    fn control_dt(&self, config: &Config) -> f32 {
        match self {
            Viewed::Landing(_) => landing2d::FRAME,
            Viewed::Targets(_) => config.targets2d.control_dt,
            Viewed::Quad(_) => 1.0 / config.quad3d.control_hz as f32,
            Viewed::Waypoints(w) => 1.0 / w.airframe().control_hz() as f32,
        }
    }

    /// The state after the latest reset or step, which was taken with `action` (zeros at a
    /// reset).
    fn sample(&mut self, config: &Config, action: &[f32]) -> Sample {
        let a = |i: usize| clamp_action(action.get(i).copied());
        match self {
            Viewed::Landing(w) => {
                let s = w.state();
                let mut act = [0.0; 4];
                for (i, t) in act.iter_mut().take(3).enumerate() {
                    let v = action.get(i).copied().unwrap_or(0.0);
                    *t = match config.landing2d.actions {
                        LandingActions::Binary => (v > 0.5) as u8 as f32,
                        LandingActions::Continuous => v.clamp(0.0, 1.0),
                    };
                }
                Sample {
                    pos: [s.x, s.y, 0.0],
                    angle: s.angle,
                    speed: s.speed(),
                    tilt_deg: s.angle.abs().to_degrees(),
                    act,
                    fuel: Some(w.fuel()),
                    ..Sample::default()
                }
            }
            Viewed::Targets(w) => {
                let s = w.state();
                let (l, r) = if action.is_empty() {
                    (0.0, 0.0)
                } else {
                    w.throttles(action)
                };
                let t = w.current_target();
                Sample {
                    pos: [s.x, s.y, 0.0],
                    angle: s.angle,
                    speed: s.speed(),
                    tilt_deg: s.angle.abs().to_degrees(),
                    act: [l, r, 0.0, 0.0],
                    target: Some([t.0, t.1, 0.0]),
                    ..Sample::default()
                }
            }
            Viewed::Quad(w) => {
                let s = w.sim().state();
                Sample {
                    pos: s.position.to_array(),
                    quat: s.rotation.to_array(),
                    speed: s.velocity.length(),
                    tilt_deg: s.tilt().to_degrees(),
                    act: [a(0), a(1), a(2), a(3)],
                    target: Some(w.goal().to_array()),
                    ..Sample::default()
                }
            }
            Viewed::Waypoints(w) => {
                let r = w.rotation();
                let up = (r * rapier3d::prelude::Vector::Z).z.clamp(-1.0, 1.0);
                let speed = w.body_mut().linvel().length();
                Sample {
                    pos: Waypoints3d::position(w).to_array(),
                    quat: r.to_array(),
                    speed,
                    tilt_deg: up.acos().to_degrees(),
                    act: [a(0), a(1), a(2), a(3)],
                    target: Some(Waypoints3d::target(w).to_array()),
                    ..Sample::default()
                }
            }
        }
    }

    /// The episode's fixed geometry, read right after its reset.
    fn episode_geometry(&self) -> Value {
        match self {
            Viewed::Landing(w) => json!({ "platform": [w.platform().0, w.platform().1] }),
            Viewed::Targets(w) => {
                json!({ "targets": w.targets().iter().map(|t| [t.0, t.1]).collect::<Vec<_>>() })
            }
            Viewed::Quad(w) => json!({
                "goals": w.task().goals.iter().map(|g| g.to_array()).collect::<Vec<_>>()
            }),
            Viewed::Waypoints(_) => json!({}),
        }
    }

    /// What every episode shares: the world's extent, obstacles, vehicle and actuators.
    fn scene(&self, config: &Config) -> Value {
        match self {
            Viewed::Landing(_) => json!({
                "dim": 2, "vehicle": "lander",
                "width": landing2d::WIDTH, "height": landing2d::HEIGHT,
                "ground": landing2d::GROUND_Y, "margin": landing2d::BOUNDS_MARGIN,
                "body_half": [landing2d::DRONE_HALF.0, landing2d::DRONE_HALF.1],
                "platform_half": [landing2d::PLATFORM_HALF.0, landing2d::PLATFORM_HALF.1],
                "fuel": config.landing2d.fuel,
                "actuators": ["main", "left", "right"], "range": [0.0, 1.0],
            }),
            Viewed::Targets(_) => {
                let c = &config.targets2d;
                json!({
                    "dim": 2, "vehicle": "twin",
                    "width": crate::worlds::planar::targets2d::SIZE,
                    "height": crate::worlds::planar::targets2d::SIZE,
                    "arm": c.arm, "reach_radius": c.reach_radius,
                    "fail_distance": c.fail_distance,
                    "body_half": [c.arm, 0.06],
                    "actuators": ["left", "right"], "range": [0.0, 1.0],
                })
            }
            Viewed::Quad(w) => {
                let t = w.task();
                json!({
                    "dim": 3, "vehicle": "quadrotor",
                    "arm": config.quad3d.arm, "draw_scale": 5.0,
                    "bounds_min": t.bounds_min.to_array(), "bounds_max": t.bounds_max.to_array(),
                    "obstacles": t.obstacles,
                    "goal_radius": config.quad3d.success_radius,
                    "actuators": ["rotor 0 (front left)", "rotor 1 (front right)",
                                  "rotor 2 (back right)", "rotor 3 (back left)"],
                    "range": [-1.0, 1.0],
                })
            }
            Viewed::Waypoints(_) => {
                let c = &config.waypoints3d;
                let mut scene = json!({
                    "dim": 3,
                    "bounds_min": c.bounds_min, "bounds_max": c.bounds_max,
                    "target_min": c.target_min, "target_max": c.target_max,
                    "target_radius": c.target_radius,
                    "obstacles": [],
                    "range": [-1.0, 1.0],
                });
                let extra = match config.waypoints3d.vehicle {
                    crate::config::VehicleName::Quadrotor => json!({
                        "vehicle": "quadrotor", "arm": config.quad3d.arm, "draw_scale": 5.0,
                        "actuators": ["rotor 0 (front left)", "rotor 1 (front right)",
                                      "rotor 2 (back right)", "rotor 3 (back left)"],
                    }),
                    crate::config::VehicleName::Tailsitter => {
                        let t = &config.tailsitter;
                        json!({
                            "vehicle": "tailsitter", "draw_scale": 2.0,
                            "body_half": t.body_half, "rotor_offset": t.rotor_offset,
                            "elevon_offset": t.elevon_offset, "elevon_arm": t.elevon_arm,
                            "actuators": ["left rotor", "right rotor", "left elevon",
                                          "right elevon"],
                        })
                    }
                };
                if let (Value::Object(s), Value::Object(e)) = (&mut scene, extra) {
                    s.extend(e);
                }
                scene
            }
        }
    }
}

/// One recorded episode: its summary and its kept frames, channel by channel.
#[derive(Debug, Clone)]
pub struct ReplayEpisode {
    /// The episode's seed.
    pub seed: u64,
    /// How it ended.
    pub outcome: Outcome,
    /// Whether it counts as a success.
    pub success: bool,
    /// Undiscounted return.
    pub ret: f32,
    /// Control steps flown.
    pub steps: u32,
    /// Targets reached.
    pub targets: u32,
    /// Each named reward term summed over the episode.
    pub term_sums: Vec<f32>,
    /// Kept frames: channel name → value per frame (unquantised).
    pub channels: BTreeMap<String, Vec<f32>>,
    geometry: Value,
    visited: Vec<[f32; 3]>,
}

/// A recorded replay, ready to write.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Title shown on the page.
    pub title: String,
    /// The world's name.
    pub world: String,
    /// Seconds per control step.
    pub dt: f32,
    /// Control steps per kept frame.
    pub stride: u32,
    /// Reward-term names.
    pub terms: Vec<String>,
    /// The episodes.
    pub episodes: Vec<ReplayEpisode>,
    scene: Value,
}

/// Flies `episodes` evaluation episodes (seeds as `eval` draws them from `seed`) of the world in
/// `config` with `act` choosing each action, and records them for a replay.
pub fn record_replay(
    config: &Config,
    act: &mut ActFn<'_>,
    episodes: usize,
    seed: u64,
    title: &str,
) -> Result<Replay> {
    let config = &config.for_evaluation();
    let mut viewed = Viewed::new(config);
    let dt = viewed.control_dt(config);
    let stride = ((1.0 / dt) / FRAMES_PER_SECOND + 1e-3).round().max(1.0) as u32;
    let terms: Vec<String> = viewed
        .world()
        .reward_terms()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let dim = if matches!(viewed, Viewed::Landing(_) | Viewed::Targets(_)) {
        2
    } else {
        3
    };
    let n_act = viewed.scene(config)["actuators"]
        .as_array()
        .map_or(0, |a| a.len());
    let obs_dim = viewed.world().obs_dim();
    let mut raw = vec![0.0; obs_dim];
    let mut action = Vec::new();
    let mut out = Vec::with_capacity(episodes);
    for k in 0..episodes as u64 {
        let ep_seed = eval_episode_seed(seed, k);
        viewed.world().reset(ep_seed, &mut raw);
        let geometry = viewed.episode_geometry();
        let mut samples = vec![viewed.sample(config, &[])];
        let mut sums = vec![vec![0.0f32; terms.len()]];
        let mut reached = vec![0u32];
        let mut total = vec![0.0f32; terms.len()];
        let (mut ret, mut steps) = (0.0f32, 0u32);
        let last = loop {
            act(&raw, &mut action).context("replay: the policy failed to act")?;
            let step = viewed.world().step(&action, &mut raw);
            ret += step.reward;
            steps += 1;
            for (t, v) in total.iter_mut().zip(step.info.terms) {
                *t += v;
            }
            samples.push(viewed.sample(config, &action));
            sums.push(total.clone());
            reached.push(step.info.targets);
            if step.terminated || step.truncated {
                break step.info;
            }
        };
        // Targets flown to, in order (a new one appears whenever the current one changes).
        let mut visited: Vec<[f32; 3]> = Vec::new();
        for s in &samples {
            if let Some(t) = s.target {
                if visited.last() != Some(&t) {
                    visited.push(t);
                }
            }
        }
        let keep: Vec<usize> = (0..samples.len())
            .filter(|&i| i % stride as usize == 0 || i + 1 == samples.len())
            .collect();
        let mut channels: BTreeMap<String, Vec<f32>> = BTreeMap::new();
        let mut put = |name: &str, f: &dyn Fn(usize) -> f32| {
            channels.insert(name.to_string(), keep.iter().map(|&i| f(i)).collect());
        };
        put("x", &|i| samples[i].pos[0]);
        put("y", &|i| samples[i].pos[1]);
        if dim == 3 {
            put("z", &|i| samples[i].pos[2]);
            for (c, name) in ["qx", "qy", "qz", "qw"].iter().enumerate() {
                put(name, &|i| samples[i].quat[c]);
            }
        } else {
            put("ang", &|i| samples[i].angle);
        }
        put("spd", &|i| samples[i].speed);
        put("tilt", &|i| samples[i].tilt_deg);
        // Actuators: the mean command over the steps a kept frame stands for (a bang-bang
        // thruster shows its duty cycle rather than whichever step was kept).
        let mut duty = vec![[0.0f32; 4]; samples.len()];
        let mut from = 0;
        for &i in &keep {
            let span = (from + 1).min(i)..=i;
            let n = span.clone().count().max(1) as f32;
            duty[i] =
                std::array::from_fn(|c| span.clone().map(|s| samples[s].act[c]).sum::<f32>() / n);
            from = i;
        }
        for (c, name) in ["a0", "a1", "a2", "a3"].iter().enumerate().take(n_act) {
            put(name, &|i| duty[i][c]);
        }
        if samples[0].fuel.is_some() {
            put("fuel", &|i| samples[i].fuel.unwrap_or(0.0));
        }
        if samples[0].target.is_some() {
            put("tg", &|i| reached[i] as f32);
            for (c, name) in ["tx", "ty", "tz"].iter().enumerate().take(dim) {
                put(name, &|i| samples[i].target.unwrap_or_default()[c]);
            }
        }
        for (t, _) in terms.iter().enumerate() {
            put(&format!("r{t}"), &|i| sums[i][t]);
        }
        out.push(ReplayEpisode {
            seed: ep_seed,
            outcome: last.end_outcome(),
            success: last.success,
            ret,
            steps,
            targets: last.targets,
            term_sums: total,
            channels,
            geometry,
            visited,
        });
    }
    Ok(Replay {
        title: title.to_string(),
        world: config.world_label(),
        dt,
        stride,
        terms,
        scene: viewed.scene(config),
        episodes: out,
    })
}

impl Replay {
    /// The replay's data as the player reads it: quantised, delta-coded channels.
    pub fn to_json(&self) -> Value {
        let episodes: Vec<Value> = self
            .episodes
            .iter()
            .map(|e| {
                let ch: serde_json::Map<String, Value> = e
                    .channels
                    .iter()
                    .map(|(name, values)| {
                        let s = scale_of(name);
                        let mut prev = 0i64;
                        let deltas: Vec<i64> = values
                            .iter()
                            .map(|&v| {
                                let q = if v.is_finite() {
                                    (v as f64 * s).round() as i64
                                } else {
                                    prev
                                };
                                let d = q - prev;
                                prev = q;
                                d
                            })
                            .collect();
                        (name.clone(), json!(deltas))
                    })
                    .collect();
                json!({
                    "seed": e.seed.to_string(),
                    "outcome": e.outcome.as_str(),
                    "success": e.success,
                    "return": (e.ret as f64 * 100.0).round() / 100.0,
                    "steps": e.steps,
                    "targets": e.targets,
                    "term_sums": e.term_sums.iter().map(|v| (*v as f64 * 100.0).round() / 100.0)
                        .collect::<Vec<_>>(),
                    "geometry": e.geometry,
                    "visited": e.visited,
                    "ch": ch,
                })
            })
            .collect();
        let scales: serde_json::Map<String, Value> = self
            .episodes
            .first()
            .map(|e| {
                e.channels
                    .keys()
                    .map(|k| (k.clone(), json!(scale_of(k))))
                    .collect()
            })
            .unwrap_or_default();
        json!({
            "format": "flightschool-replay/1",
            "title": self.title,
            "world": self.world,
            "dt": self.dt,
            "stride": self.stride,
            "terms": self.terms,
            "scene": self.scene,
            "scales": scales,
            "episodes": episodes,
        })
    }

    /// Whether the player needs three.js.
    pub fn is_3d(&self) -> bool {
        self.scene["dim"] == 3
    }

    /// The whole page.
    pub fn to_html(&self) -> Result<String> {
        let payload = pack(self.to_json().to_string().as_bytes())?;
        let three = if self.is_3d() {
            pack(THREE.as_bytes())?
        } else {
            String::new()
        };
        Ok(TEMPLATE
            .replace("{{TITLE}}", &escape_html(&self.title))
            .replace("{{THREE}}", &three)
            .replace("{{PAYLOAD}}", &payload)
            .replace("{{PLAYER}}", PLAYER))
    }

    /// Writes the page to `path`; returns its size in bytes.
    pub fn write_html(&self, path: &Path) -> Result<u64> {
        let html = self.to_html()?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        }
        std::fs::write(path, &html)
            .with_context(|| format!("{}: cannot write the replay", path.display()))?;
        Ok(html.len() as u64)
    }
}

/// gzip, then base64: how the page carries its data and three.js.
fn pack(bytes: &[u8]) -> Result<String> {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    gz.write_all(bytes)?;
    Ok(base64::engine::general_purpose::STANDARD.encode(gz.finish()?))
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
