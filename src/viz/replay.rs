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

use crate::config::Config;
use crate::eval::{eval_episode_seed, ActFn};
use crate::worlds::{kind, Outcome, ReplayView};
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
    let mut world: Box<dyn ReplayView> = (kind(config.env.name).make)(config);
    let dt = world.control_dt();
    let stride = ((1.0 / dt) / FRAMES_PER_SECOND + 1e-3).round().max(1.0) as u32;
    let terms: Vec<String> = world.reward_terms().iter().map(|s| s.to_string()).collect();
    let scene = world.scene(config);
    let dim = if scene["dim"] == 2 { 2 } else { 3 };
    let n_act = scene["actuators"].as_array().map_or(0, |a| a.len());
    let obs_dim = world.obs_dim();
    let mut raw = vec![0.0; obs_dim];
    let mut action = Vec::new();
    let mut out = Vec::with_capacity(episodes);
    for k in 0..episodes as u64 {
        let ep_seed = eval_episode_seed(seed, k);
        world.reset(ep_seed, &mut raw);
        let geometry = world.episode_geometry();
        let mut samples = vec![world.sample(&[])];
        let mut sums = vec![vec![0.0f32; terms.len()]];
        let mut reached = vec![0u32];
        let mut total = vec![0.0f32; terms.len()];
        let (mut ret, mut steps) = (0.0f32, 0u32);
        let last = loop {
            act(&raw, &mut action).context("replay: the policy failed to act")?;
            let step = world.step(&action, &mut raw);
            ret += step.reward;
            steps += 1;
            for (t, v) in total.iter_mut().zip(step.info.terms) {
                *t += v;
            }
            samples.push(world.sample(&action));
            sums.push(total.clone());
            reached.push(step.info.targets);
            if step.terminated || step.truncated {
                break step.info;
            }
        };
        // Targets flown to, in order (a new one appears whenever the current one changes); a
        // moving reference draws its curve instead.
        let mut visited: Vec<[f32; 3]> = Vec::new();
        let moving = geometry.get("reference").is_some();
        for s in samples.iter().filter(|_| !moving) {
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
        scene,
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
        crate::fsio::write_atomic_io(path, html.as_bytes())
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
