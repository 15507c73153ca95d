//! The replay buffer of the off-policy learners: raw transitions in a ring, sampled uniformly
//! with the run's seeded generator.
//!
//! Each transition is (observation, action, reward, next observation, terminated). The next
//! observation of a finished episode is its final observation (not the first of the next
//! episode), and only a termination stops the bootstrap: a truncation (the time limit) keeps
//! γ·Q(s′, a′) in the target. Observations are stored raw; learners normalise a batch when they
//! draw it, with the statistics of that moment.

use crate::snapshot::Snapshot;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A ring of transitions.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<f32>,
    /// Where the next transition goes.
    pos: usize,
    /// Transitions held (≤ capacity).
    len: usize,
}

/// A batch drawn from the buffer, row-aligned.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// Rows.
    pub size: usize,
    /// Observations, `size × obs_dim` (raw until a learner normalises them).
    pub obs: Vec<f32>,
    /// Actions as the world took them, `size × act_dim`.
    pub actions: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Next observations, `size × obs_dim`.
    pub next_obs: Vec<f32>,
    /// 1 where the episode terminated at this step (no bootstrap), else 0.
    pub terminated: Vec<f32>,
}

impl Batch {
    /// Rows `range` of the batch, as a batch of their own.
    pub fn rows(&self, range: std::ops::Range<usize>) -> Batch {
        let d = self.obs.len() / self.size.max(1);
        let w = self.actions.len() / self.size.max(1);
        let (a, b) = (range.start, range.end);
        Batch {
            size: b - a,
            obs: self.obs[a * d..b * d].to_vec(),
            actions: self.actions[a * w..b * w].to_vec(),
            rewards: self.rewards[a..b].to_vec(),
            next_obs: self.next_obs[a * d..b * d].to_vec(),
            terminated: self.terminated[a..b].to_vec(),
        }
    }
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions of `obs_dim` observations and `act_dim`
    /// actions. The memory is reserved as it fills (a config's whole buffer was checked against
    /// the machine's memory when it loaded).
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> ReplayBuffer {
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            obs: Vec::new(),
            next_obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: Vec::new(),
            pos: 0,
            len: 0,
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Stores one transition, overwriting the oldest once full.
    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: f32, next: &[f32], term: bool) {
        debug_assert_eq!(obs.len(), self.obs_dim);
        debug_assert_eq!(action.len(), self.act_dim);
        let (d, w) = (self.obs_dim, self.act_dim);
        let term = if term { 1.0 } else { 0.0 };
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.next_obs.extend_from_slice(next);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.terminated.push(term);
            self.len += 1;
        } else {
            let i = self.pos;
            self.obs[i * d..(i + 1) * d].copy_from_slice(obs);
            self.next_obs[i * d..(i + 1) * d].copy_from_slice(next);
            self.actions[i * w..(i + 1) * w].copy_from_slice(action);
            self.rewards[i] = reward;
            self.terminated[i] = term;
        }
        self.pos = (self.pos + 1) % self.capacity;
    }

    /// Draws `size` transitions uniformly (with replacement) with `rng` into `out`.
    pub fn sample_into(&self, size: usize, rng: &mut ChaCha8Rng, out: &mut Batch) {
        assert!(self.len > 0, "sampling an empty replay buffer");
        let (d, w) = (self.obs_dim, self.act_dim);
        out.size = size;
        for v in [
            &mut out.obs,
            &mut out.actions,
            &mut out.rewards,
            &mut out.next_obs,
            &mut out.terminated,
        ] {
            v.clear();
        }
        for _ in 0..size {
            let i = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[i * d..(i + 1) * d]);
            out.actions
                .extend_from_slice(&self.actions[i * w..(i + 1) * w]);
            out.rewards.push(self.rewards[i]);
            out.next_obs
                .extend_from_slice(&self.next_obs[i * d..(i + 1) * d]);
            out.terminated.push(self.terminated[i]);
        }
    }

    /// Saves every transition and the ring's position under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        s.put(&format!("{prefix}obs"), &self.obs);
        s.put(&format!("{prefix}next_obs"), &self.next_obs);
        s.put(&format!("{prefix}actions"), &self.actions);
        s.put(&format!("{prefix}rewards"), &self.rewards);
        s.put(&format!("{prefix}terminated"), &self.terminated);
        s.set_meta(&format!("{prefix}len"), self.len);
        s.set_meta(&format!("{prefix}pos"), self.pos);
    }

    /// Restores what [`ReplayBuffer::save_state`] saved into a buffer of the same shape.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<()> {
        let len: usize = s.meta_parsed(&format!("{prefix}len"))?;
        let pos: usize = s.meta_parsed(&format!("{prefix}pos"))?;
        if len > self.capacity || pos >= self.capacity.max(1) {
            anyhow::bail!(
                "the replay buffer holds {len} transitions at position {pos}, more than this \
                 run's capacity of {}",
                self.capacity
            );
        }
        let (d, w) = (self.obs_dim, self.act_dim);
        self.obs = s.get_len(&format!("{prefix}obs"), len * d)?;
        self.next_obs = s.get_len(&format!("{prefix}next_obs"), len * d)?;
        self.actions = s.get_len(&format!("{prefix}actions"), len * w)?;
        self.rewards = s.get_len(&format!("{prefix}rewards"), len)?;
        self.terminated = s.get_len(&format!("{prefix}terminated"), len)?;
        (self.len, self.pos) = (len, pos);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_ring_overwrites_the_oldest_and_samples_what_it_holds() {
        let mut b = ReplayBuffer::new(3, 2, 1);
        for k in 0..5 {
            let x = k as f32;
            b.push(&[x, x], &[x], x, &[x + 1.0, x + 1.0], k == 4);
        }
        assert_eq!(b.len(), 3);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut batch = Batch::default();
        b.sample_into(64, &mut rng, &mut batch);
        assert_eq!(batch.obs.len(), 128);
        for (i, &r) in batch.rewards.iter().enumerate() {
            assert!((2.0..=4.0).contains(&r), "the oldest two are gone: {r}");
            assert_eq!(batch.obs[2 * i], r);
            assert_eq!(batch.next_obs[2 * i], r + 1.0);
            assert_eq!(batch.actions[i], r);
            assert_eq!(batch.terminated[i], if r == 4.0 { 1.0 } else { 0.0 });
        }
        let mut again = Batch::default();
        b.sample_into(64, &mut ChaCha8Rng::seed_from_u64(7), &mut again);
        assert_eq!(batch, again, "sampling is seeded");
    }

    #[test]
    fn a_saved_buffer_restores_exactly() {
        let mut b = ReplayBuffer::new(4, 1, 1);
        for k in 0..6 {
            b.push(&[k as f32], &[0.5], 1.0, &[0.0], false);
        }
        let mut s = Snapshot::new();
        b.save_state(&mut s, "replay.");
        let mut c = ReplayBuffer::new(4, 1, 1);
        c.load_state(&s, "replay.").unwrap();
        assert_eq!(format!("{b:?}"), format!("{c:?}"));
        let mut small = ReplayBuffer::new(2, 1, 1);
        let e = small.load_state(&s, "replay.").unwrap_err().to_string();
        assert!(e.contains("capacity of 2"), "{e}");
    }
}
