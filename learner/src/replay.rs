//! Uniform replay buffer (a ring of fixed capacity) and the minibatch layout the updates read.

use common::ipc::wire::Transition;
use rand::{Rng, RngExt};

/// A minibatch, column-major with one column per sample.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    /// obs_dim × B
    pub(crate) obs: Vec<f32>,
    /// obs_dim × B
    pub(crate) next_obs: Vec<f32>,
    /// (obs_dim + act_dim) × B: the Q network's dense input [s; a].
    pub(crate) obs_act: Vec<f32>,
    pub(crate) skills: Vec<u16>,
    /// The task reward of each transition (mode `sac`).
    pub(crate) rewards: Vec<f32>,
    /// 1.0 where the episode terminated (no bootstrap), else 0.0; time-limit ends bootstrap.
    pub(crate) dones: Vec<f32>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.skills.len()
    }

    pub fn is_empty(&self) -> bool {
        self.skills.is_empty()
    }
}

pub struct ReplayBuffer {
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<f32>,
    skills: Vec<u16>,
}

impl ReplayBuffer {
    /// Storage grows as transitions arrive, up to `capacity`, so small runs stay small.
    pub fn new(obs_dim: usize, act_dim: usize, capacity: usize) -> Self {
        ReplayBuffer {
            obs_dim,
            act_dim,
            capacity,
            len: 0,
            next: 0,
            obs: Vec::new(),
            next_obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            skills: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn insert(&mut self, t: &Transition) {
        let (o, a) = (self.obs_dim, self.act_dim);
        let (obs, next_obs, action) = (&t.obs[..o], &t.next_obs[..o], &t.action[..a]);
        let done = if t.terminated != 0 { 1.0 } else { 0.0 };
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.next_obs.extend_from_slice(next_obs);
            self.actions.extend_from_slice(action);
            self.rewards.push(t.task_reward);
            self.dones.push(done);
            self.skills.push(t.skill as u16);
            self.len += 1;
        } else {
            let i = self.next;
            self.obs[i * o..][..o].copy_from_slice(obs);
            self.next_obs[i * o..][..o].copy_from_slice(next_obs);
            self.actions[i * a..][..a].copy_from_slice(action);
            self.rewards[i] = t.task_reward;
            self.dones[i] = done;
            self.skills[i] = t.skill as u16;
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// Fills `batch` with `size` transitions drawn uniformly with replacement.
    pub fn sample(&self, size: usize, rng: &mut impl Rng, batch: &mut Batch) {
        assert!(self.len > 0, "sampling an empty replay buffer");
        let (o, a) = (self.obs_dim, self.act_dim);
        batch.obs_dim = o;
        batch.act_dim = a;
        for v in [&mut batch.obs, &mut batch.next_obs, &mut batch.obs_act, &mut batch.rewards, &mut batch.dones] {
            v.clear();
        }
        batch.skills.clear();
        for _ in 0..size {
            let i = rng.random_range(0..self.len);
            let obs = &self.obs[i * o..][..o];
            batch.obs.extend_from_slice(obs);
            batch.next_obs.extend_from_slice(&self.next_obs[i * o..][..o]);
            batch.obs_act.extend_from_slice(obs);
            batch.obs_act.extend_from_slice(&self.actions[i * a..][..a]);
            batch.rewards.push(self.rewards[i]);
            batch.dones.push(self.dones[i]);
            batch.skills.push(self.skills[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn transition(k: u32) -> Transition {
        let mut t = Transition { skill: k % 3, task_reward: k as f32, terminated: (k % 2) as u8, ..Default::default() };
        t.obs[..2].copy_from_slice(&[k as f32, -(k as f32)]);
        t.next_obs[..2].copy_from_slice(&[k as f32 + 0.5, 0.0]);
        t.action[0] = k as f32 * 10.0;
        t
    }

    #[test]
    fn ring_overwrites_oldest_and_batches_keep_fields_together() {
        let mut rb = ReplayBuffer::new(2, 1, 4);
        for k in 0..6 {
            rb.insert(&transition(k));
        }
        assert_eq!(rb.len(), 4);
        let mut batch = Batch::default();
        rb.sample(64, &mut ChaCha8Rng::seed_from_u64(0), &mut batch);
        assert_eq!(batch.len(), 64);
        let mut seen = std::collections::BTreeSet::new();
        for b in 0..64 {
            let k = batch.rewards[b];
            seen.insert(k as u32);
            assert_eq!(&batch.obs[b * 2..b * 2 + 2], &[k, -k]);
            assert_eq!(batch.next_obs[b * 2], k + 0.5);
            assert_eq!(&batch.obs_act[b * 3..b * 3 + 3], &[k, -k, k * 10.0]);
            assert_eq!(batch.skills[b], (k as u16) % 3);
            assert_eq!(batch.dones[b], (k as u32 % 2) as f32);
        }
        // Transitions 0 and 1 were overwritten by 4 and 5.
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![2, 3, 4, 5]);
    }
}
