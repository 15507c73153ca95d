//! Typed run configuration: every hyperparameter and reward constant with its default, in one place.
//!
//! A config is a TOML file with one section per concern, and each section has a file here: its
//! struct, its `Default` impl (*the* place where its defaults are named) and its `validate`.
//! Unknown keys are rejected, and [`Config::validate`] checks ranges section by section. `--set section.key=value` overrides are applied to the TOML
//! table before it is typed, so they get the same checks and error messages as the file.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

mod a2c;
mod delivery3d;
mod env;
mod landing2d;
pub mod limits;
mod mc;
mod off_policy;
mod on_policy;
mod policy;
mod ppo;
mod quad3d;
mod randomize;
mod reinforce;
mod targets2d;
mod track3d;
mod train;
mod waypoints3d;

pub use a2c::*;
pub use delivery3d::*;
pub use env::*;
pub use landing2d::*;
pub use limits::WorldChecks;
pub use mc::*;
pub use off_policy::{OffPolicyKeys, SacConfig, Td3Config};
pub use on_policy::OnPolicyKeys;
pub use policy::*;
pub use ppo::*;
pub use quad3d::*;
pub use randomize::*;
pub use reinforce::*;
pub use targets2d::*;
pub use track3d::*;
pub use train::*;
pub use waypoints3d::{
    RotorResponse, TailsitterConfig, VehicleName, Waypoints3dConfig, Waypoints3dReward,
};

/// The configuration `train` uses when it gets no `--config`: PPO on `landing2d`.
pub const EMBEDDED_DEFAULT: &str = include_str!("../../configs/landing2d-ppo.toml");

/// A bad config value: which file, which key, and what was expected. Displays as one line.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file (or `--set`, or `<embedded default>`) the value came from.
    pub source: String,
    /// Dotted key path, e.g. `ppo.learning_rate`.
    pub key: String,
    /// What was expected, and what was found.
    pub expected: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.source, self.expected)
        } else {
            write!(f, "{}: key `{}`: {}", self.source, self.key, self.expected)
        }
    }
}

impl std::error::Error for ConfigError {}

/// The whole resolved configuration of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// World selection and vectorisation.
    pub env: EnvSection,
    /// Algorithm selection, seed, length, evaluation and output.
    pub train: TrainSection,
    /// Network architecture and initialisation.
    pub policy: PolicySection,
    /// Physics and reward constants of `landing2d`.
    pub landing2d: Landing2dConfig,
    /// The quadrotor, its reward and the 3D tasks (`hover3d`, `navigate3d`, `mission3d`).
    pub quad3d: Quad3dConfig,
    /// The reference trajectories of `track3d` (flown by the `[quad3d]` airframe).
    pub track3d: Track3dConfig,
    /// The pads, obstacle layouts and landing rule of `delivery3d` (flown by the `[quad3d]`
    /// airframe).
    pub delivery3d: Delivery3dConfig,
    /// REINFORCE hyperparameters.
    pub reinforce: ReinforceConfig,
    /// A2C hyperparameters.
    pub a2c: A2cConfig,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// TD3 hyperparameters.
    pub td3: Td3Config,
    /// SAC hyperparameters.
    pub sac: SacConfig,
    /// Physics, targets and reward constants of `targets2d`.
    pub targets2d: Targets2dConfig,
    /// Tabular Monte Carlo control hyperparameters.
    pub mc: McConfig,
    /// Arena, targets and reward of `waypoints3d`.
    pub waypoints3d: Waypoints3dConfig,
    /// The tailsitter airframe (`waypoints3d.vehicle = "tailsitter"`).
    pub tailsitter: TailsitterConfig,
    /// Airframe, actuator, sensor and wind randomisation of the 3D worlds (off by default).
    pub randomize: RandomizeConfig,
}

/// Collects range violations while validating.
struct Checker<'a> {
    source: &'a str,
    first: Option<ConfigError>,
}

impl Checker<'_> {
    fn check(&mut self, ok: bool, key: &str, expected: impl FnOnce() -> String) {
        if !ok && self.first.is_none() {
            self.first = Some(ConfigError {
                source: self.source.to_string(),
                key: key.to_string(),
                expected: expected(),
            });
        }
    }
    fn positive(&mut self, key: &str, v: f64) {
        self.check(v > 0.0 && v.is_finite(), key, || {
            format!("expected a number > 0, got {v}")
        });
    }
    fn non_negative(&mut self, key: &str, v: f64) {
        self.check(v >= 0.0 && v.is_finite(), key, || {
            format!("expected a number >= 0, got {v}")
        });
    }
    fn unit(&mut self, key: &str, v: f64) {
        self.check((0.0..=1.0).contains(&v), key, || {
            format!("expected a number in [0, 1], got {v}")
        });
    }
    fn at_least(&mut self, key: &str, v: usize, min: usize) {
        self.check(v >= min, key, || {
            format!("expected an integer >= {min}, got {v}")
        });
    }
}

impl Config {
    /// Parses a TOML document (from `source`, used in messages), applies `overrides`
    /// (`section.key=value`), types and validates it: every section's ranges and the sane
    /// bounds that need no world. `crate::memory::config_from_toml_str` adds the checks that
    /// need the worlds (episode length, the machine's memory); runs load through it.
    pub fn from_toml_str(
        text: &str,
        source: &str,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        Config::from_toml_str_with(text, source, overrides, None)
    }

    /// As [`Config::from_toml_str`], with the checks that need the worlds when `world` is given
    /// (in the order they always ran: the bounds, then whether the run fits).
    pub fn from_toml_str_with(
        text: &str,
        source: &str,
        overrides: &[String],
        world: Option<&dyn WorldChecks>,
    ) -> Result<Config, ConfigError> {
        Config::parse(text, source, overrides, world)
    }

    /// As [`Config::from_toml_str`], for a config recorded with a past run (a checkpoint's
    /// metadata): using one allocates no rollout.
    pub fn from_recorded_toml(text: &str, source: &str) -> Result<Config, ConfigError> {
        Config::parse(text, source, &[], None)
    }

    fn parse(
        text: &str,
        source: &str,
        overrides: &[String],
        world: Option<&dyn WorldChecks>,
    ) -> Result<Config, ConfigError> {
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| ConfigError {
            source: source.to_string(),
            key: String::new(),
            expected: format!("not valid TOML{}: {}", line_of(text, &e), e.message()),
        })?;
        for item in overrides {
            apply_override(&mut table, item)?;
        }
        let source_for = |path: &str| {
            if overrides
                .iter()
                .any(|o| o.starts_with(path) && !path.is_empty())
            {
                format!("{source} (with --set)")
            } else {
                source.to_string()
            }
        };
        let config: Config =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let path = e.path().to_string();
                let path = if path == "." { String::new() } else { path };
                ConfigError {
                    source: source_for(&path),
                    key: path,
                    expected: e.inner().message().to_string(),
                }
            })?;
        config
            .validate_with(source, world)
            .and_then(|()| match world {
                Some(w) => w.fits(&config, source),
                None => Ok(()),
            })
            .map_err(|mut e| {
                e.source = source_for(&e.key);
                e
            })?;
        Ok(config)
    }

    /// Reads `path` (or the embedded default when `None`) and applies `overrides`, checked as
    /// [`Config::from_toml_str`] checks (`crate::memory::load_config` adds the world checks).
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
        Config::load_with(path, overrides, None)
    }

    /// As [`Config::load`], with the checks that need the worlds when `world` is given.
    pub fn load_with(
        path: Option<&Path>,
        overrides: &[String],
        world: Option<&dyn WorldChecks>,
    ) -> Result<Config, ConfigError> {
        match path {
            None => {
                Config::from_toml_str_with(EMBEDDED_DEFAULT, "<embedded default>", overrides, world)
            }
            Some(p) => {
                let name = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|e| ConfigError {
                    source: name.clone(),
                    key: String::new(),
                    expected: format!("cannot read config file: {e}"),
                })?;
                Config::from_toml_str_with(&text, &name, overrides, world)
            }
        }
    }

    /// The config that held-out evaluation runs: training-only curricula (air starts) off.
    pub fn for_evaluation(&self) -> Config {
        let mut c = self.clone();
        c.quad3d.hover.air_start_fraction = 0.0;
        c.quad3d.mission.air_start_fraction = 0.0;
        c.delivery3d.air_start_fraction = 0.0;
        c.delivery3d.train_margin = 0.0;
        c.track3d.train_shapes.clear();
        c.track3d.train_period_s = [0.0, 0.0];
        c
    }

    /// The world as runs are named after it: the world's name, and for `waypoints3d` its vehicle
    /// too (`waypoints3d-tailsitter`), so that runs of different vehicles never share a name.
    pub fn world_label(&self) -> String {
        match self.env.name {
            EnvName::Waypoints3d => format!(
                "{}-{}",
                self.env.name.as_str(),
                self.waypoints3d.vehicle.as_str()
            ),
            name => name.as_str().to_string(),
        }
    }

    /// The resolved config as TOML (what the run directory and checkpoints record).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a typed config always serialises")
    }

    /// Checks every value's range, section by section (each section's checks sit beside its
    /// struct), then the sane bounds of [`limits`] that need no world; the first violation is
    /// returned.
    pub fn validate(&self, source: &str) -> Result<(), ConfigError> {
        self.validate_with(source, None)
    }

    /// As [`Config::validate`], with the bounds that need the worlds when `world` is given.
    pub fn validate_with(
        &self,
        source: &str,
        world: Option<&dyn WorldChecks>,
    ) -> Result<(), ConfigError> {
        let mut c = Checker {
            source,
            first: None,
        };
        self.env.validate(&mut c);
        self.train.validate(&mut c);
        self.policy.validate(&mut c);
        self.landing2d.validate(&mut c);
        self.quad3d.validate(&mut c);
        self.track3d
            .validate(&mut c, &self.quad3d, self.env.name == EnvName::Track3d);
        self.delivery3d.validate(&mut c);
        self.waypoints3d.validate(&mut c);
        self.tailsitter.validate(&mut c);
        self.reinforce.validate(&mut c);
        self.a2c.validate(&mut c);
        self.ppo.validate(&mut c);
        self.td3.validate(&mut c);
        self.sac.validate(&mut c);
        self.targets2d.validate(&mut c);
        self.mc.validate(&mut c);
        self.randomize.validate(&mut c, self.env.name);
        c.check(
            !(self.train.algo.is_off_policy() && self.policy.shared_trunk),
            "policy.shared_trunk",
            || {
                format!(
                    "`{}` trains separate actor and critic networks; expected false",
                    self.train.algo.as_str()
                )
            },
        );
        limits::check_bounds(self, &mut c, world);
        match c.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// " at line N" for a TOML parse error, when it has a position.
fn line_of(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!(" at line {line}")
        }
        None => String::new(),
    }
}

/// Applies one `section.key=value` override to the raw table. The value is read as a TOML
/// value (`3e-4`, `true`, `[64, 64]`, `"ppo"`); anything that does not parse is taken as a string.
pub fn apply_override(table: &mut toml::Table, item: &str) -> Result<(), ConfigError> {
    let err = |key: &str, expected: String| ConfigError {
        source: "--set".to_string(),
        key: key.to_string(),
        expected,
    };
    let (path, raw) = item
        .split_once('=')
        .ok_or_else(|| err(item, "expected section.key=value".into()))?;
    let path = path.trim();
    let raw = raw.trim();
    let value: toml::Value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = path.split('.').collect();
    if parts.len() < 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(err(path, "expected section.key=value".into()));
    }
    let mut node = table;
    for part in &parts[..parts.len() - 1] {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| err(path, format!("`{part}` is a value, not a section")))?;
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_is_valid() {
        let c = Config::load(None, &[]).unwrap();
        assert_eq!(c.train.algo, AlgoName::Ppo);
        assert_eq!(c.env.name, EnvName::Landing2d);
    }

    #[test]
    fn overrides_apply_and_are_checked() {
        let c = Config::from_toml_str("", "x.toml", &["ppo.learning_rate=1e-3".into()]).unwrap();
        assert_eq!(c.ppo.learning_rate, 1e-3);
        let e = Config::from_toml_str("", "x.toml", &["ppo.learning_rate=-1".into()]).unwrap_err();
        assert_eq!(e.key, "ppo.learning_rate");
        let e = Config::from_toml_str("", "x.toml", &["ppo.lr=1".into()]).unwrap_err();
        assert!(e.expected.contains("unknown field"), "{e}");
    }

    #[test]
    fn the_notebook_reward_loads_under_its_old_name() {
        let text = "[landing2d]\nreward = \"seed\"\n[landing2d.seed_reward]\ncrash_penalty = 1.0\n";
        let c = Config::from_toml_str(text, "x.toml", &[]).unwrap();
        assert_eq!(c.landing2d.reward, LandingReward::Notebook);
        assert_eq!(c.landing2d.notebook_reward.crash_penalty, 1.0);
        assert!(c.to_toml().contains("reward = \"notebook\""));
    }

    #[test]
    fn resolved_config_round_trips() {
        let c = Config::default();
        let back = Config::from_toml_str(&c.to_toml(), "resolved", &[]).unwrap();
        assert_eq!(c, back);
    }
}
