//! Many copies of a world stepped side by side, with one documented autoreset rule.
//!
//! **Autoreset rule** (the Stable-Baselines3 one): when a world's episode ends inside
//! [`VecEnv::step`], its last observation is copied to [`VecEnv::final_obs`] and the world is
//! reset at once, so [`VecEnv::obs`] always holds observations the policy can act on. Truncated
//! episodes are bootstrapped by the algorithms from `final_obs`; terminated ones are not.
//!
//! Episode seeds come from the vector's own seeded generator, drawn in world order, so a run is
//! the same whether the worlds step on one thread or many.

use super::group::{Separate, StepTimes, WorldGroup};
use super::{kind, make_world, ActionSpace, Info, Outcome, Step, World, MAX_REWARD_TERMS};
use crate::config::Config;
use crate::parallel::Lanes;
use crate::snapshot::Snapshot;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// One group's share of a vectorised step: the group, its observation rows, its step results,
/// its actions and its worlds' pending reset seeds.
struct GroupItem<'a> {
    group: &'a mut Box<dyn WorldGroup>,
    obs: &'a mut [f32],
    steps: &'a mut [Step],
    actions: &'a [f32],
    resets: &'a mut [Option<u64>],
}

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRecord {
    /// Undiscounted sum of rewards.
    pub ret: f32,
    /// Control steps taken.
    pub length: u32,
    /// How it ended.
    pub outcome: Outcome,
    /// Whether it counts as a success.
    pub success: bool,
    /// Targets (goals, pickups) reached in the episode.
    pub targets: u32,
    /// Each named reward term summed over the episode (in [`World::reward_terms`] order), when
    /// the code that ran the episode tracked them ([`VecEnv`] does).
    pub terms: Option<[f32; MAX_REWARD_TERMS]>,
}

impl EpisodeRecord {
    /// The record of an episode that returned `ret` over `length` steps and ended with `last`.
    pub fn ended(ret: f32, length: u32, last: &Info) -> EpisodeRecord {
        EpisodeRecord {
            ret,
            length,
            outcome: last.end_outcome(),
            success: last.success,
            targets: last.targets,
            terms: None,
        }
    }
}

/// A batch of worlds of one kind, held in groups that step together (one per lane for the 3D
/// worlds, one per world otherwise).
pub struct VecEnv {
    groups: Vec<Box<dyn WorldGroup>>,
    /// Number of worlds.
    len: usize,
    obs_dim: usize,
    action_space: ActionSpace,
    /// Current observations, `num_envs × obs_dim`, row-major.
    pub obs: Vec<f32>,
    /// Last observation of the episode that ended at the latest step, per world (valid where
    /// `dones[i]`).
    pub final_obs: Vec<f32>,
    /// Results of the latest step, per world.
    pub steps: Vec<Step>,
    returns: Vec<f32>,
    lengths: Vec<u32>,
    term_sums: Vec<[f32; MAX_REWARD_TERMS]>,
    finished: Vec<EpisodeRecord>,
    rng: ChaCha8Rng,
    lanes: Arc<Lanes>,
    /// Each world's episode in progress as its reset seed and the actions taken since: enough to
    /// rebuild the world exactly (worlds are deterministic) when a run resumes.
    episode_seeds: Vec<u64>,
    episode_actions: Vec<Vec<f32>>,
    /// Seeds of the worlds to reset at the end of the current step (`None` between steps).
    pending_resets: Vec<Option<u64>>,
    /// The `[randomize]` strength episodes are reset with from now on (1 = full).
    strength: f32,
    /// The strength each world's episode in progress was reset with.
    episode_strengths: Vec<f32>,
}

impl VecEnv {
    /// Wraps `worlds` (all of one kind, each stepping alone) and resets each from seeds drawn
    /// from `seed`.
    pub fn new(worlds: Vec<Box<dyn World>>, seed: u64) -> VecEnv {
        let groups = worlds
            .into_iter()
            .map(|w| Box::new(Separate(vec![w])) as Box<dyn WorldGroup>)
            .collect();
        VecEnv::grouped(groups, seed)
    }

    /// Wraps `groups` (worlds of one kind) and resets each world, in group order, from seeds
    /// drawn from `seed`.
    pub fn grouped(groups: Vec<Box<dyn WorldGroup>>, seed: u64) -> VecEnv {
        let n: usize = groups.iter().map(|g| g.len()).sum();
        assert!(n > 0, "a VecEnv needs at least one world");
        let obs_dim = groups[0].obs_dim();
        let action_space = groups[0].action_space();
        let mut env = VecEnv {
            groups,
            len: n,
            obs_dim,
            action_space,
            obs: vec![0.0; n * obs_dim],
            final_obs: vec![0.0; n * obs_dim],
            steps: vec![
                Step {
                    reward: 0.0,
                    terminated: false,
                    truncated: false,
                    info: Info::default(),
                };
                n
            ],
            returns: vec![0.0; n],
            lengths: vec![0; n],
            term_sums: vec![[0.0; MAX_REWARD_TERMS]; n],
            finished: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            lanes: Lanes::single(),
            episode_seeds: vec![0; n],
            episode_actions: vec![Vec::new(); n],
            pending_resets: vec![None; n],
            strength: 1.0,
            episode_strengths: vec![1.0; n],
        };
        for i in 0..n {
            let s = env.rng.random::<u64>();
            env.reset_episode(i, s);
        }
        env
    }

    /// `num_envs` worlds of the kind `config` names, reset from episode seeds drawn from `seed`
    /// (as [`VecEnv::new`]) and stepped across `lanes` (`None`: on the calling thread). Worlds
    /// that can share their physics form one group per lane. Every `VecEnv` the program builds
    /// from a config is built here.
    pub fn from_config(
        config: &Config,
        num_envs: usize,
        seed: u64,
        lanes: Option<Arc<Lanes>>,
    ) -> VecEnv {
        let threads = lanes.as_ref().map_or(1, |l| l.threads());
        let env = match kind(config.env.name).group {
            Some(make_group) => {
                let n = num_envs.max(1);
                let k = threads.clamp(1, n);
                let groups = (0..k)
                    .map(|g| make_group(config, n * (g + 1) / k - n * g / k))
                    .collect();
                VecEnv::grouped(groups, seed)
            }
            None => VecEnv::new((0..num_envs).map(|_| make_world(config)).collect(), seed),
        };
        match lanes {
            Some(lanes) => env.with_lanes(lanes),
            None => env,
        }
    }

    /// The group holding world `i`, and `i`'s index in it.
    fn locate(&self, mut i: usize) -> (usize, usize) {
        for (g, group) in self.groups.iter().enumerate() {
            if i < group.len() {
                return (g, i);
            }
            i -= group.len();
        }
        panic!("world index out of range")
    }

    /// Starts world `i`'s next episode from `seed` (writing its first observation), and starts
    /// its episode log.
    fn reset_episode(&mut self, i: usize, seed: u64) {
        let d = self.obs_dim;
        let (g, j) = self.locate(i);
        self.groups[g].reset(j, seed, &mut self.obs[i * d..(i + 1) * d]);
        self.begin_episode_log(i, seed);
    }

    /// Starts world `i`'s episode log: its reset seed, no actions yet.
    fn begin_episode_log(&mut self, i: usize, seed: u64) {
        self.episode_seeds[i] = seed;
        self.episode_strengths[i] = self.strength;
        self.episode_actions[i].clear();
    }

    /// Steps the worlds across `lanes` (in parallel; the result is the same on any number).
    pub fn with_lanes(mut self, lanes: Arc<Lanes>) -> VecEnv {
        self.lanes = lanes;
        self
    }

    /// The threads this vector steps its worlds on, which the algorithms share for their
    /// gradients.
    pub fn lanes(&self) -> &Arc<Lanes> {
        &self.lanes
    }

    /// Number of worlds.
    pub fn num_envs(&self) -> usize {
        self.len
    }

    /// Number of groups the worlds step in (worlds of one group share their physics).
    pub fn num_groups(&self) -> usize {
        self.groups.len()
    }

    /// Values per observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The worlds' action space.
    pub fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    /// Names of the reward terms.
    pub fn reward_terms(&self) -> &'static [&'static str] {
        self.groups[0].reward_terms()
    }

    /// Whether world `i`'s episode ended at the latest step.
    pub fn done(&self, i: usize) -> bool {
        self.steps[i].terminated || self.steps[i].truncated
    }

    /// Steps every world with its slice of `actions` (`num_envs × action width`), resetting
    /// the ones whose episode ended (see the module's autoreset rule).
    pub fn step(&mut self, actions: &[f32]) {
        let d = self.obs_dim;
        let w = self.action_space.width();
        assert_eq!(actions.len(), self.len * w, "one action per world");
        self.for_each_group(actions, |item| {
            item.group.step(item.actions, item.obs, item.steps);
        });
        let mut any_ended = false;
        for i in 0..self.len {
            self.episode_actions[i].extend_from_slice(&actions[i * w..(i + 1) * w]);
            let step = self.steps[i];
            self.returns[i] += step.reward;
            self.lengths[i] += 1;
            for (sum, t) in self.term_sums[i].iter_mut().zip(step.info.terms) {
                *sum += t;
            }
            if step.terminated || step.truncated {
                let row = i * d..(i + 1) * d;
                self.final_obs[row.clone()].copy_from_slice(&self.obs[row.clone()]);
                let mut record = EpisodeRecord::ended(self.returns[i], self.lengths[i], &step.info);
                record.terms = Some(std::mem::take(&mut self.term_sums[i]));
                self.finished.push(record);
                self.returns[i] = 0.0;
                self.lengths[i] = 0;
                let seed = self.rng.random::<u64>();
                self.begin_episode_log(i, seed);
                self.pending_resets[i] = Some(seed);
                any_ended = true;
            }
        }
        if any_ended {
            self.reset_ended();
        }
    }

    /// Calls `work` on every group with its share of the rows, across the lanes (each group on
    /// one lane, so its worlds stay in that core's cache). `actions` may be empty (no step).
    fn for_each_group(&mut self, actions: &[f32], work: impl Fn(&mut GroupItem<'_>) + Sync) {
        let (d, w) = (self.obs_dim, self.action_space.width());
        let mut items = Vec::with_capacity(self.groups.len());
        let (mut obs, mut steps) = (&mut self.obs[..], &mut self.steps[..]);
        let (mut acts, mut resets) = (actions, &mut self.pending_resets[..]);
        for group in self.groups.iter_mut() {
            let n = group.len();
            let (o, rest_obs) = obs.split_at_mut(n * d);
            let (s, rest_steps) = steps.split_at_mut(n);
            let (r, rest_resets) = resets.split_at_mut(n);
            let a = if acts.is_empty() {
                acts
            } else {
                let (a, rest) = acts.split_at(n * w);
                acts = rest;
                a
            };
            items.push(GroupItem {
                group,
                obs: o,
                steps: s,
                actions: a,
                resets: r,
            });
            (obs, steps, resets) = (rest_obs, rest_steps, rest_resets);
        }
        if self.lanes.threads() > 1 && items.len() > 1 {
            self.lanes.for_each_mut(&mut items, work);
        } else {
            items.iter_mut().for_each(work);
        }
    }

    /// Resets the worlds with a pending seed, each on the lane that steps it: a world's state
    /// then stays in that core's cache (rebuilt by the calling thread instead, the other lane's
    /// worlds measured slower on their next steps).
    fn reset_ended(&mut self) {
        let d = self.obs_dim;
        self.for_each_group(&[], |item| {
            for (j, seed) in item.resets.iter_mut().enumerate() {
                if let Some(seed) = seed.take() {
                    item.group.reset(j, seed, &mut item.obs[j * d..(j + 1) * d]);
                }
            }
        });
    }

    /// Sets how wide the `[randomize]` ranges are for the episodes reset from now on (training's
    /// curriculum, [`crate::config::RandomizeConfig::strength_at`]); episodes in progress keep
    /// theirs.
    pub fn set_randomize_strength(&mut self, strength: f32) {
        if strength != self.strength {
            self.give_every_world_strength(strength);
        }
    }

    /// Sets the `[randomize]` strength and starts every world's episode again from its own
    /// seed under it: the episodes a vector of worlds begins with are drawn at full strength,
    /// so a run whose curriculum starts below full restarts them before its first step.
    pub fn restart_at_strength(&mut self, strength: f32) {
        if strength == self.strength {
            return;
        }
        self.give_every_world_strength(strength);
        for i in 0..self.episode_seeds.len() {
            let seed = self.episode_seeds[i];
            self.reset_episode(i, seed);
        }
    }

    /// Sets the strength of every world, and of the episodes reset from now on.
    fn give_every_world_strength(&mut self, strength: f32) {
        self.strength = strength;
        for g in &mut self.groups {
            for j in 0..g.len() {
                g.set_randomize_strength(j, strength);
            }
        }
    }

    /// Starts (from zero) or stops keeping each group's [`StepTimes`].
    pub fn set_step_timing(&mut self, on: bool) {
        for g in &mut self.groups {
            g.set_timing(on);
        }
    }

    /// Where the world steps went since timing started, summed over the groups (CPU time: the
    /// groups on different lanes add up), for worlds that break their steps down.
    pub fn step_times(&self) -> Option<StepTimes> {
        let mut total = StepTimes::default();
        let mut any = false;
        for g in &self.groups {
            if let Some(t) = g.step_times() {
                total.add(&t);
                any = true;
            }
        }
        any.then_some(total)
    }

    /// Episodes finished since the last call.
    pub fn take_finished(&mut self) -> Vec<EpisodeRecord> {
        std::mem::take(&mut self.finished)
    }

    /// Resets world `i` from `seed` (used by evaluation to pick episodes exactly).
    pub fn reset_world(&mut self, i: usize, seed: u64) {
        self.returns[i] = 0.0;
        self.lengths[i] = 0;
        self.term_sums[i] = [0.0; MAX_REWARD_TERMS];
        self.reset_episode(i, seed);
    }

    /// Saves under `prefix` what [`VecEnv::restore_state`] needs to continue exactly: the episode-seed
    /// generator, each world's episode in progress (its reset seed and the actions since), the
    /// episodes' running sums, and the current observations (to check the replay against).
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        s.put_rng(&format!("{prefix}rng"), &self.rng);
        s.put(&format!("{prefix}episode_seeds"), &self.episode_seeds);
        let lengths: Vec<u64> = self
            .episode_actions
            .iter()
            .map(|a| a.len() as u64)
            .collect();
        s.put(&format!("{prefix}episode_action_counts"), &lengths);
        let all: Vec<f32> = self.episode_actions.concat();
        s.put(&format!("{prefix}episode_actions"), &all);
        s.put(&format!("{prefix}returns"), &self.returns);
        s.put(&format!("{prefix}lengths"), &self.lengths);
        let sums: Vec<f32> = self.term_sums.iter().flatten().copied().collect();
        s.put(&format!("{prefix}term_sums"), &sums);
        s.put(&format!("{prefix}obs"), &self.obs);
        if self.episode_strengths.iter().any(|&v| v != 1.0) || self.strength != 1.0 {
            s.put(
                &format!("{prefix}episode_strengths"),
                &self.episode_strengths,
            );
            s.put(&format!("{prefix}strength"), &[self.strength]);
        }
    }

    /// Continues from a [`VecEnv::save_state`] of a vector of the same worlds: restores the
    /// generator and the running sums, and rebuilds each world's episode in progress by resetting
    /// it with its seed and replaying its actions. Returns whether the replayed observations
    /// equal the saved ones bit for bit (they do on the same build; another build or CPU may
    /// round the physics differently).
    pub fn restore_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<bool> {
        let n = self.len;
        let (d, w) = (self.obs_dim, self.action_space.width());
        let key = |k: &str| format!("{prefix}{k}");
        let seeds = s.get_len::<u64>(&key("episode_seeds"), n)?;
        let counts = s.get_len::<u64>(&key("episode_action_counts"), n)?;
        let total: u64 = counts.iter().sum();
        let actions = s.get_len::<f32>(&key("episode_actions"), total as usize)?;
        let saved_obs = s.get_len::<f32>(&key("obs"), n * d)?;
        let returns = s.get_len::<f32>(&key("returns"), n)?;
        let lengths = s.get_len::<u32>(&key("lengths"), n)?;
        let sums = s.get_len::<f32>(&key("term_sums"), n * MAX_REWARD_TERMS)?;
        if counts.iter().any(|&c| !(c as usize).is_multiple_of(w)) {
            anyhow::bail!(
                "tensor `{}` is not a whole number of actions",
                key("episode_actions")
            );
        }
        let (strengths, strength) = if s.contains(&key("episode_strengths")) {
            let strength = s.get_len::<f32>(&key("strength"), 1)?[0];
            (s.get_len::<f32>(&key("episode_strengths"), n)?, strength)
        } else {
            (vec![1.0; n], 1.0)
        };
        let mut episodes = Vec::with_capacity(n);
        let mut start = 0usize;
        for i in 0..n {
            let (g, j) = self.locate(i);
            self.groups[g].set_randomize_strength(j, strengths[i]);
            let end = start + counts[i] as usize;
            episodes.push((seeds[i], &actions[start..end]));
            self.episode_seeds[i] = seeds[i];
            self.episode_strengths[i] = strengths[i];
            self.episode_actions[i].clear();
            self.episode_actions[i].extend_from_slice(&actions[start..end]);
            start = end;
            self.returns[i] = returns[i];
            self.lengths[i] = lengths[i];
            self.term_sums[i]
                .copy_from_slice(&sums[i * MAX_REWARD_TERMS..(i + 1) * MAX_REWARD_TERMS]);
        }
        let mut first = 0;
        for group in &mut self.groups {
            let k = group.len();
            let rows = first * d..(first + k) * d;
            group.replay(
                &episodes[first..first + k],
                &mut self.obs[rows],
                &mut self.steps[first..first + k],
            );
            first += k;
        }
        self.give_every_world_strength(strength);
        self.rng = s.get_rng(&key("rng"))?;
        self.finished.clear();
        let exact = self
            .obs
            .iter()
            .zip(&saved_obs)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        Ok(exact)
    }
}
