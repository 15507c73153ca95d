//! Worlds that step together in one call: a [`WorldGroup`]. The 3D worlds group their drones in
//! one shared rapier world (see [`super::vehicles::fleet`]), which pays rapier's fixed cost per
//! step once for the whole group; other worlds step one by one ([`Separate`]).
//!
//! A world's episode never depends on the other worlds of its group, so a run is the same
//! however its worlds are grouped (one group per lane, one per world).

use super::{ActionSpace, Step, World};
use std::time::{Duration, Instant};

/// Worlds of one kind that step together. World `i`'s observation row is
/// `obs[i·obs_dim .. (i+1)·obs_dim]` and its action `actions[i·width .. (i+1)·width]`.
pub trait WorldGroup: Send {
    /// Number of worlds.
    fn len(&self) -> usize;
    /// Whether the group has no worlds.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Values per observation.
    fn obs_dim(&self) -> usize;
    /// The action space.
    fn action_space(&self) -> ActionSpace;
    /// Names of the reward terms.
    fn reward_terms(&self) -> &'static [&'static str];
    /// Starts world `i`'s next episode from `seed`, writing its first observation into `obs`
    /// (that world's row only).
    fn reset(&mut self, i: usize, seed: u64, obs: &mut [f32]);
    /// Advances every world one control step with its action, writing every observation into
    /// `obs` and every result into `steps`.
    fn step(&mut self, actions: &[f32], obs: &mut [f32], steps: &mut [Step]);
    /// How wide the `[randomize]` ranges are for world `i`'s episodes reset from now on.
    fn set_randomize_strength(&mut self, i: usize, strength: f32);
    /// Rebuilds an episode in progress in every world: world `i` reset from `episodes[i].0`,
    /// then stepped with the actions `episodes[i].1` (a whole number of actions), leaving its
    /// last observation in `obs` and its last step's result in `steps` (unchanged when it took
    /// no action).
    fn replay(&mut self, episodes: &[(u64, &[f32])], obs: &mut [f32], steps: &mut [Step]);
    /// Starts (`true`, from zero) or stops keeping [`StepTimes`]; groups that cannot break
    /// their steps down ignore it.
    fn set_timing(&mut self, _on: bool) {}
    /// Where the steps went since timing started, for groups that keep it.
    fn step_times(&self) -> Option<StepTimes> {
        None
    }
}

/// Worlds that each own their physics, stepped one after the other.
pub struct Separate(pub Vec<Box<dyn World>>);

impl WorldGroup for Separate {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn obs_dim(&self) -> usize {
        self.0[0].obs_dim()
    }
    fn action_space(&self) -> ActionSpace {
        self.0[0].action_space()
    }
    fn reward_terms(&self) -> &'static [&'static str] {
        self.0[0].reward_terms()
    }
    fn reset(&mut self, i: usize, seed: u64, obs: &mut [f32]) {
        self.0[i].reset(seed, obs);
    }
    fn step(&mut self, actions: &[f32], obs: &mut [f32], steps: &mut [Step]) {
        let (d, w) = (self.obs_dim(), self.action_space().width());
        for (((world, obs), step), action) in self
            .0
            .iter_mut()
            .zip(obs.chunks_mut(d))
            .zip(steps.iter_mut())
            .zip(actions.chunks(w))
        {
            *step = world.step(action, obs);
        }
    }
    fn set_randomize_strength(&mut self, i: usize, strength: f32) {
        self.0[i].set_randomize_strength(strength);
    }
    fn replay(&mut self, episodes: &[(u64, &[f32])], obs: &mut [f32], steps: &mut [Step]) {
        let (d, w) = (self.obs_dim(), self.action_space().width());
        for (i, (seed, actions)) in episodes.iter().enumerate() {
            let row = &mut obs[i * d..(i + 1) * d];
            self.0[i].reset(*seed, row);
            for action in actions.chunks(w) {
                steps[i] = self.0[i].step(action, row);
            }
        }
    }
}

/// [`WorldGroup::replay`] for worlds that can only step together: every episode is replayed in
/// one pass of lock steps, each world reset at the step that makes its replay end with the
/// longest one's. Before its reset a world steps with zero actions, which changes nothing of
/// its replayed episode (the reset starts it afresh) nor of the others (their episodes never
/// depend on each other).
pub fn replay_in_lock_step(
    group: &mut dyn WorldGroup,
    episodes: &[(u64, &[f32])],
    obs: &mut [f32],
    steps: &mut [Step],
) {
    let (d, w) = (group.obs_dim(), group.action_space().width());
    let counts: Vec<usize> = episodes.iter().map(|(_, a)| a.len() / w).collect();
    let longest = counts.iter().copied().max().unwrap_or(0);
    let mut actions = vec![0.0; episodes.len() * w];
    let mut scratch = steps.to_vec();
    for t in 0..=longest {
        for (i, (seed, _)) in episodes.iter().enumerate() {
            if longest - counts[i] == t {
                group.reset(i, *seed, &mut obs[i * d..(i + 1) * d]);
            }
        }
        if t == longest {
            break;
        }
        for (i, (_, episode)) in episodes.iter().enumerate() {
            let start = longest - counts[i];
            let a = &mut actions[i * w..(i + 1) * w];
            if t >= start {
                a.copy_from_slice(&episode[(t - start) * w..(t - start + 1) * w]);
            } else {
                a.fill(0.0);
            }
        }
        group.step(&actions, obs, &mut scratch);
        for (i, step) in steps.iter_mut().enumerate() {
            if t >= longest - counts[i] {
                *step = scratch[i];
            }
        }
    }
}

/// Where a group's world steps spend their time (summed over its worlds), for `bench`'s
/// world-step breakdown; kept only while timing is on ([`WorldGroup::set_timing`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimes {
    /// Rapier's physics steps.
    pub physics: Duration,
    /// Rotor commands, rotor response, thrust, torques, drag and wind written onto the bodies.
    pub forces: Duration,
    /// Contact look-ups after each physics step (obstacles, ground).
    pub contacts: Duration,
    /// Observations: state reads, range-finder rays, sensor noise, action history.
    pub observation: Duration,
    /// Reward terms and the episode's rules (goals, bounds, tilt, success).
    pub rules: Duration,
    /// Episode resets (spawn draw, perturbation draw, body replaced).
    pub resets: Duration,
}

impl StepTimes {
    /// The sum of every share.
    pub fn total(&self) -> Duration {
        self.physics + self.forces + self.contacts + self.observation + self.rules + self.resets
    }

    /// `self + other`, share by share.
    pub fn add(&mut self, other: &StepTimes) {
        self.physics += other.physics;
        self.forces += other.forces;
        self.contacts += other.contacts;
        self.observation += other.observation;
        self.rules += other.rules;
        self.resets += other.resets;
    }
}

/// A stopwatch that charges the time since its last lap to one share of [`StepTimes`], or does
/// nothing (not even read the clock) when timing is off.
pub struct Laps(Option<Instant>);

impl Laps {
    /// Starts timing when `on`.
    pub fn start(on: bool) -> Laps {
        Laps(on.then(Instant::now))
    }

    /// Adds the time since the last lap to `share` (when timing).
    pub fn lap(&mut self, share: &mut Duration) {
        if let Some(t) = &mut self.0 {
            let now = Instant::now();
            *share += now - *t;
            *t = now;
        }
    }
}
