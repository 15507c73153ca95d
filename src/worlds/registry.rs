//! The world registry: one [`WorldKind`] per world kind, and [`kind`], the one place that maps
//! the config's world name to it.
//!
//! Everything the rest of the program asks of a world goes through its entry: `make_world`
//! (training, evaluation, the Python bindings), replays (`viz::replay`), the memory estimate
//! (`memory`), the episode-length bound and trajectory plots (`viz::trajectories`).
//!
//! Adding a world: its own file(s) under `src/worlds/` with a `pub const KIND: WorldKind` (and a
//! [`ReplayView`] impl), its config section (`src/config/<world>.rs`, a field of `Config`, its
//! `validate` call and an `EnvName` variant with its name), and one line in [`kind`] below.

use super::view::{ReplayView, TrajectoryPlot};
use super::{World, WorldGroup};
use crate::config::{Config, EnvName};

/// Builds this many worlds of one kind that share their physics.
pub type MakeGroup = fn(&Config, usize) -> Box<dyn WorldGroup>;

/// Everything the program asks of one world kind.
#[derive(Clone, Copy)]
pub struct WorldKind {
    /// Builds one world of this kind from the config, as a replay can view it (training uses
    /// it as a plain [`World`], see [`WorldKind::make_world`]).
    pub make: fn(&Config) -> Box<dyn ReplayView>,
    /// Builds this many worlds of this kind sharing their physics, for worlds that can (the 3D
    /// worlds: one rapier world per group); `None` steps each world alone.
    pub group: Option<MakeGroup>,
    /// Memory one world holds once built, reset and stepped, KB (measured; see
    /// `memory::estimate::world_bytes`).
    pub footprint_kb: f64,
    /// The key of the world's episode length, and that length in control steps.
    pub episode_steps: fn(&Config) -> (&'static str, u64),
    /// What a trajectory plot draws besides the flights (from the evaluation config), or
    /// `None` for worlds that do not draw trajectories.
    pub trajectories: Option<fn(&Config) -> TrajectoryPlot>,
}

impl WorldKind {
    /// One world of this kind, for stepping.
    pub fn make_world(&self, config: &Config) -> Box<dyn World> {
        (self.make)(config)
    }

    /// Names of the observation values of this kind's world under `config`, in order.
    pub fn observation_names(&self, config: &Config) -> Vec<String> {
        (self.make)(config).observation_names()
    }

    /// How an action of this kind's world under `config` becomes actuator commands (the
    /// checkpoint metadata `action_map`), for worlds that describe it.
    pub fn action_map(&self, config: &Config) -> Option<serde_json::Value> {
        (self.make)(config).action_map()
    }
}

/// The registry entry of world `name`: the one place a world kind is registered.
pub fn kind(name: EnvName) -> &'static WorldKind {
    use super::{planar, quad3d, waypoints3d};
    match name {
        EnvName::Landing2d => &planar::landing2d::KIND,
        EnvName::Targets2d => &planar::targets2d::KIND,
        EnvName::Hover3d => &quad3d::hover::KIND,
        EnvName::Navigate3d => &quad3d::navigate::KIND,
        EnvName::Mission3d => &quad3d::mission::KIND,
        EnvName::Waypoints3d => &waypoints3d::KIND,
        EnvName::Track3d => &quad3d::track::KIND,
        EnvName::Delivery3d => &quad3d::delivery::KIND,
    }
}

/// Control steps of an episode of `secs` seconds at `hz` (at least one).
pub fn steps_of(secs: f32, hz: u32) -> u64 {
    (secs as f64 * hz as f64).round().max(1.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every world kind, by its configs' name.
    const ALL: [&str; 8] = [
        "landing2d",
        "targets2d",
        "hover3d",
        "navigate3d",
        "mission3d",
        "waypoints3d",
        "track3d",
        "delivery3d",
    ];

    fn config_of(name: &str) -> Config {
        Config::from_toml_str(&format!("[env]\nname = \"{name}\"\n"), "x.toml", &[]).unwrap()
    }

    #[test]
    fn every_entry_names_its_observation_and_episode() {
        for name in ALL {
            let config = config_of(name);
            let k = kind(config.env.name);
            let world = k.make_world(&config);
            let names = k.observation_names(&config);
            assert_eq!(names.len(), world.obs_dim(), "{name}: {names:?}");
            let (key, steps) = (k.episode_steps)(&config);
            assert!(key.contains('.') && steps >= 1, "{name}: {key} {steps}");
            assert!(k.footprint_kb > 0.0, "{name}");
            let view = (k.make)(&config);
            assert!(view.control_dt() > 0.0, "{name}");
            let dim = view.scene(&config)["dim"].as_u64();
            assert_eq!(
                dim == Some(3),
                k.trajectories.is_some(),
                "{name}: the 3D worlds draw trajectories"
            );
        }
    }
}
