//! What TD3 and SAC share: the replay buffer filled from the vectorised worlds, the schedule of
//! gradient updates per env step, the twin critics with their target copies, the value head the
//! actor's value estimate is distilled into (so that a checkpoint's `value` network means what
//! it means for PPO), the statistics of a logged update, and the training state.
//!
//! One [`crate::algos::Algorithm::update`] call steps every world `n_steps` times. Before
//! `learning_starts` env steps the actions are uniformly random; after, each env step owes
//! `updates_per_step` critic updates, and every `policy_delay`-th critic update is followed by
//! the actor's. The learner keeps its networks as flat vectors ([`nets::FlatNet`]) and writes
//! the actor and the value head back into the run's [`ActorCritic`] at the end of each call, so
//! evaluation, checkpoints and export see the policy as it is.

pub mod losses;
pub mod nets;
pub mod plain;
pub mod replay;

use crate::config::{OffPolicyKeys, PolicySection};
use crate::metrics::UpdateStats;
use crate::parallel::Lanes;
use crate::policy::actor_critic::q_network;
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use losses::CriticGrads;
use nets::FlatNet;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};
use std::ops::Range;

use replay::{Batch, ReplayBuffer};

/// What an off-policy learner adds to [`OffPolicy`]: its actor's behaviour and its update.
pub trait OffPolicyLearner {
    /// The shared state.
    fn base(&mut self) -> &mut OffPolicy;
    /// Actions for normalised observations `obs` (one row per world), exploring.
    fn act(&self, obs: &[f32], rng: &mut ChaCha8Rng) -> Vec<f32>;
    /// One critic update (and the actor's when it is due).
    fn learn(
        &mut self,
        policy: &ActorCritic,
        rng: &mut ChaCha8Rng,
        lanes: &Lanes,
    ) -> candle_core::Result<()>;
}

/// One logged update's collection: `n_steps` steps of every world (random actions while warming
/// up, the learner's after), each followed by the critic updates it owes.
pub fn collect_and_learn<L: OffPolicyLearner>(
    learner: &mut L,
    env: &mut VecEnv,
    policy: &mut ActorCritic,
    rng: &mut ChaCha8Rng,
    n_steps: usize,
) -> candle_core::Result<()> {
    let lanes = env.lanes().clone();
    let n = env.num_envs();
    for _ in 0..n_steps {
        let base = learner.base();
        let obs = base.observe(env, policy).to_vec();
        let actions = if base.warming_up() {
            OffPolicy::random_actions(rng, n * base.act_dim)
        } else {
            learner.act(&obs, rng)
        };
        learner.base().step_worlds(env, &actions);
        while learner.base().owes_update() {
            learner.learn(policy, rng, &lanes)?;
        }
    }
    Ok(())
}

/// The state both off-policy learners share.
pub struct OffPolicy {
    /// The shared hyperparameters.
    pub keys: OffPolicyKeys,
    /// The transitions so far.
    pub buffer: ReplayBuffer,
    /// The twin critics Q₁, Q₂ over (observation, action) rows.
    pub critics: [FlatNet; 2],
    /// Their target copies.
    pub critic_targets: [FlatNet; 2],
    /// The value head V(s), fitted to the actor's value estimate.
    pub value: FlatNet,
    /// Env steps collected so far (summed over worlds).
    pub steps_seen: u64,
    /// Critic updates made so far.
    pub critic_updates: u64,
    /// Actor updates made so far.
    pub actor_updates: u64,
    /// Compute the gradients with the fused kernels (else with plain candle ops).
    pub fused: bool,
    /// Values per observation.
    pub obs_dim: usize,
    /// Values per action.
    pub act_dim: usize,
    /// The batch drawn last (normalised observations).
    pub batch: Batch,
    sums: Sums,
    prev_obs: Vec<f32>,
    norm_scratch: Vec<f32>,
}

/// Statistics summed over one logged update.
#[derive(Debug, Default, Clone)]
struct Sums {
    critic_loss: f64,
    q_mean: f64,
    grad_norm: f64,
    critic_count: u32,
    actor_loss: f64,
    entropy: f64,
    actor_count: u32,
}

/// What an actor step measured, for the logged update's means.
#[derive(Debug, Clone, Copy, Default)]
pub struct ActorStats {
    /// The actor's loss.
    pub loss: f32,
    /// The policy's entropy estimate (SAC: −mean log π; TD3: 0).
    pub entropy: f32,
}

/// A seed for the critics' initial weights, derived from the run's seed (the actor's come from
/// the run's own generator as every policy's do).
const CRITIC_SEED_SALT: u64 = 0x0ff_9011c7;

impl OffPolicy {
    /// The shared state for a policy of `obs_dim` observations and `act_dim` actions, its
    /// critics shaped by `[policy]` and initialised from `seed`, its value head a copy of
    /// `policy`'s.
    pub fn new(
        keys: OffPolicyKeys,
        cfg: &PolicySection,
        policy: &ActorCritic,
        seed: u64,
        fused: bool,
    ) -> candle_core::Result<OffPolicy> {
        use rand::SeedableRng;
        let (obs_dim, act_dim) = (policy.obs_dim, policy.action_width());
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ CRITIC_SEED_SALT);
        let q1 = FlatNet::from_mlp(&q_network("q1", cfg, obs_dim + act_dim, &mut rng)?)?;
        let q2 = FlatNet::from_mlp(&q_network("q2", cfg, obs_dim + act_dim, &mut rng)?)?;
        Ok(OffPolicy {
            keys,
            buffer: ReplayBuffer::new(keys.buffer_size, obs_dim, act_dim),
            critic_targets: [q1.clone(), q2.clone()],
            critics: [q1, q2],
            value: FlatNet::from_mlp(policy.value_net())?,
            steps_seen: 0,
            critic_updates: 0,
            actor_updates: 0,
            fused,
            obs_dim,
            act_dim,
            batch: Batch::default(),
            sums: Sums::default(),
            prev_obs: Vec::new(),
            norm_scratch: Vec::new(),
        })
    }

    /// Whether actions are still uniformly random (before `learning_starts`).
    pub fn warming_up(&self) -> bool {
        self.steps_seen < self.keys.learning_starts
    }

    /// Whether the actor trains yet (from `actor_starts`, or with the critic).
    pub fn actor_trains(&self) -> bool {
        self.steps_seen >= self.keys.learning_starts.max(self.keys.actor_starts)
    }

    /// Critic updates owed after the env steps so far.
    fn updates_due(&self) -> u64 {
        if self.warming_up() {
            return 0;
        }
        ((self.steps_seen - self.keys.learning_starts) as f64 * self.keys.updates_per_step) as u64
    }

    /// The worlds' current observations, normalised (and folded into `policy`'s statistics):
    /// what the actor acts on this step. Keeps the raw ones for [`OffPolicy::step_worlds`].
    pub fn observe(&mut self, env: &VecEnv, policy: &mut ActorCritic) -> &[f32] {
        self.prev_obs.clone_from(&env.obs);
        policy.prepare_obs(&self.prev_obs, true, &mut self.norm_scratch);
        &self.norm_scratch
    }

    /// `count` uniformly random actions in [−1, 1] (the warm-up's).
    pub fn random_actions(rng: &mut ChaCha8Rng, count: usize) -> Vec<f32> {
        (0..count)
            .map(|_| rng.random_range(-1.0f32..=1.0))
            .collect()
    }

    /// Steps every world with `actions` (taken on the observations of the last
    /// [`OffPolicy::observe`]) and stores the transitions.
    pub fn step_worlds(&mut self, env: &mut VecEnv, actions: &[f32]) {
        let (n, d, w) = (env.num_envs(), self.obs_dim, self.act_dim);
        env.step(actions);
        for i in 0..n {
            let s = env.steps[i];
            let done = s.terminated || s.truncated;
            let next = if done { &env.final_obs } else { &env.obs };
            self.buffer.push(
                &self.prev_obs[i * d..(i + 1) * d],
                &actions[i * w..(i + 1) * w],
                s.reward,
                &next[i * d..(i + 1) * d],
                s.terminated,
            );
        }
        self.steps_seen += n as u64;
    }

    /// Whether a critic update is owed for the env steps so far.
    pub fn owes_update(&self) -> bool {
        self.critic_updates < self.updates_due()
    }

    /// Draws a batch into [`OffPolicy::batch`], its observations normalised with `policy`'s
    /// statistics of this moment.
    pub fn draw(&mut self, policy: &ActorCritic, rng: &mut ChaCha8Rng) {
        let mut b = std::mem::take(&mut self.batch);
        self.buffer.sample_into(self.keys.batch_size, rng, &mut b);
        if let Some(norm) = &policy.obs_norm {
            norm.apply_in_place(&mut b.obs);
            norm.apply_in_place(&mut b.next_obs);
        }
        self.batch = b;
    }

    /// The last batch in two halves (computed side by side, then merged: see
    /// [`losses::CriticGrads::merge`]), with their row ranges.
    pub fn halves(&self) -> ([Batch; 2], [Range<usize>; 2]) {
        let r = losses::halves(self.batch.size);
        (
            [self.batch.rows(r[0].clone()), self.batch.rows(r[1].clone())],
            r,
        )
    }

    /// One critic update on the batch's `halves` (rows `ranges`): each half's Bellman targets
    /// from `targets_of(k, target critics)`, the twin critics' gradients of both halves side by
    /// side on `lanes` (fused or plain), merged in a fixed order — the same numbers on one lane
    /// or two — then one Adam step ([`OffPolicy::step_critics`]).
    pub fn update_critics(
        &mut self,
        halves: &[Batch; 2],
        ranges: &[Range<usize>; 2],
        lanes: &Lanes,
        targets_of: impl Fn(usize, [&FlatNet; 2]) -> candle_core::Result<Vec<f32>> + Sync,
    ) -> candle_core::Result<()> {
        let fused = self.fused;
        let targets = [&self.critic_targets[0], &self.critic_targets[1]];
        let critics = [&self.critics[0], &self.critics[1]];
        let [g1, g2] = losses::both(lanes, |k| -> candle_core::Result<CriticGrads> {
            let (half, y) = (&halves[k], targets_of(k, targets)?);
            if fused {
                Ok(losses::critic_grads(critics, half, &y))
            } else {
                plain::critic_grads(critics, half, &y)
            }
        });
        let g = CriticGrads::merge([g1?, g2?], [ranges[0].len(), ranges[1].len()]);
        self.step_critics(g, lanes);
        Ok(())
    }

    /// One Adam step of both critics on `g`, with its statistics.
    pub fn step_critics(&mut self, g: CriticGrads, lanes: &Lanes) {
        let lr = self.keys.critic_lr;
        let norm: f64 = g
            .grads
            .iter()
            .flat_map(|v| v.iter())
            .map(|&x| (x as f64) * (x as f64))
            .sum::<f64>()
            .sqrt();
        let eps = self.keys.adam_eps;
        let mut pairs: Vec<(&mut FlatNet, &Vec<f32>)> =
            self.critics.iter_mut().zip(&g.grads).collect();
        lanes.for_each_mut(&mut pairs, |(net, grad)| net.adam_step(grad, lr, eps));
        self.critic_updates += 1;
        let s = &mut self.sums;
        s.critic_loss += g.loss as f64;
        s.q_mean += g.q_mean as f64;
        s.grad_norm += norm;
        s.critic_count += 1;
    }

    /// The target critics trail the critics by τ.
    pub fn polyak_critics(&mut self) {
        let tau = self.keys.tau;
        for (t, c) in self.critic_targets.iter_mut().zip(&self.critics) {
            t.polyak_towards(c, tau);
        }
    }

    /// Records an actor step's statistics.
    pub fn record_actor(&mut self, a: ActorStats) {
        self.actor_updates += 1;
        let s = &mut self.sums;
        s.actor_loss += a.loss as f64;
        s.entropy += a.entropy as f64;
        s.actor_count += 1;
    }

    /// Rows `r` of a row-major buffer of `width` values per row.
    pub fn rows_of(v: &[f32], width: usize, r: &Range<usize>) -> Vec<f32> {
        v[r.start * width..r.end * width].to_vec()
    }

    /// Standard-normal draws, `count` of them, from the run's generator.
    pub fn normal(rng: &mut ChaCha8Rng, count: usize) -> Vec<f32> {
        (0..count).map(|_| StandardNormal.sample(rng)).collect()
    }

    /// The logged update's statistics (means since the last call), then a fresh sum. The
    /// critics' squared error is the value loss, the actor's loss the policy loss.
    pub fn take_stats(&mut self, learning_rate: f64, temperature: Option<f32>) -> UpdateStats {
        let s = std::mem::take(&mut self.sums);
        let c = s.critic_count.max(1) as f64;
        let a = s.actor_count.max(1) as f64;
        let finite = self.critics.iter().all(FlatNet::is_finite) && self.value.is_finite();
        UpdateStats {
            policy_loss: (s.actor_loss / a) as f32,
            value_loss: if finite {
                (s.critic_loss / c) as f32
            } else {
                f32::NAN
            },
            entropy: (s.entropy / a) as f32,
            learning_rate: learning_rate as f32,
            grad_norm: (s.grad_norm / c) as f32,
            q_value: (s.critic_count > 0).then(|| (s.q_mean / c) as f32),
            temperature,
            buffer_size: Some(self.buffer.len() as u64),
            ..UpdateStats::default()
        }
    }

    /// Writes the value head into `policy`.
    pub fn sync_value(&self, policy: &ActorCritic) -> candle_core::Result<()> {
        policy.value_net().set_params(&self.value.params)
    }

    /// Saves the buffer, the networks with their moments and the counters under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        self.buffer.save_state(s, &format!("{prefix}replay."));
        for (i, (c, t)) in self.critics.iter().zip(&self.critic_targets).enumerate() {
            c.save_state(s, &format!("{prefix}q{}.", i + 1));
            t.save_state(s, &format!("{prefix}q{}_target.", i + 1));
        }
        self.value.save_state(s, &format!("{prefix}value."));
        s.set_meta(&format!("{prefix}steps_seen"), self.steps_seen);
        s.set_meta(&format!("{prefix}critic_updates"), self.critic_updates);
        s.set_meta(&format!("{prefix}actor_updates"), self.actor_updates);
    }

    /// Restores what [`OffPolicy::save_state`] saved.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<()> {
        self.buffer.load_state(s, &format!("{prefix}replay."))?;
        for (i, (c, t)) in self
            .critics
            .iter_mut()
            .zip(self.critic_targets.iter_mut())
            .enumerate()
        {
            c.load_state(s, &format!("{prefix}q{}.", i + 1))?;
            t.load_state(s, &format!("{prefix}q{}_target.", i + 1))?;
        }
        self.value.load_state(s, &format!("{prefix}value."))?;
        self.steps_seen = s.meta_parsed(&format!("{prefix}steps_seen"))?;
        self.critic_updates = s.meta_parsed(&format!("{prefix}critic_updates"))?;
        self.actor_updates = s.meta_parsed(&format!("{prefix}actor_updates"))?;
        Ok(())
    }
}
