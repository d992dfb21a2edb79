//! DIAYN's discriminator q(z|s): an MLP on the raw observation with a softmax over skills,
//! trained by cross-entropy on the executed skill. Its pseudo-reward is log q(z|s) − log p(z)
//! with uniform p(z), scored on s_t — the state the action was taken in — as DIAYN's reference
//! code (haarnoja/sac `diayn.py`) and the thesis's code do (the paper writes s_{t+1}).

use common::nn::{Adam, Cache, Input, Mlp};
use faer::MatRef;
use rand::Rng;

/// Per-update statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DiscStats {
    pub loss: f32,
    pub accuracy: f32,
    pub mean_reward: f32,
}

pub struct Discriminator {
    pub net: Mlp,
    pub params: Vec<f32>,
    pub adam: Adam,
    cache: Cache,
    grads: Vec<f32>,
    d_out: Vec<f32>,
    rewards: Vec<f32>,
}

impl Discriminator {
    pub fn new(obs_dim: usize, num_skills: usize, hidden: &[usize], lr: f32, rng: &mut impl Rng) -> Self {
        let net = Mlp::new(obs_dim, 0, hidden, num_skills);
        let mut params = vec![0.0; net.num_params()];
        net.init(&mut params, rng);
        Self::from_params(net, params, Adam::new(0, lr))
    }

    pub fn from_params(net: Mlp, params: Vec<f32>, mut adam: Adam) -> Self {
        if adam.m.len() != params.len() {
            adam = Adam::new(params.len(), adam.lr);
        }
        let grads = vec![0.0; params.len()];
        Discriminator { net, params, adam, cache: Cache::default(), grads, d_out: Vec::new(), rewards: Vec::new() }
    }

    pub fn num_skills(&self) -> usize {
        self.net.out
    }

    /// log p(z) for the uniform prior.
    pub fn log_p_z(&self) -> f32 {
        -(self.num_skills() as f32).ln()
    }

    /// Scores the batch with the current parameters (the pseudo-rewards, returned), then takes
    /// one cross-entropy gradient step on the same batch.
    pub fn update(&mut self, obs: &[f32], skills: &[u16]) -> (&[f32], DiscStats) {
        let n = skills.len();
        let s = self.num_skills();
        let input = Input { dense: MatRef::from_column_major_slice(obs, self.net.dense_in, n), skills: &[] };
        self.net.forward(&self.params, input, &mut self.cache);
        self.d_out.clear();
        self.rewards.clear();
        let mut stats = DiscStats::default();
        let log_p_z = self.log_p_z();
        for (logits, &z) in self.cache.output().chunks_exact(s).zip(skills) {
            let (log_q, best) = log_softmax_at(logits, z as usize);
            stats.loss -= log_q / n as f32;
            stats.accuracy += (best == z as usize) as u8 as f32 / n as f32;
            self.rewards.push(log_q - log_p_z);
            // d CE / d logits = softmax − onehot(z)
            let lse = logits[z as usize] - log_q;
            for (k, l) in logits.iter().enumerate() {
                let p = (l - lse).exp();
                self.d_out.push((p - if k == z as usize { 1.0 } else { 0.0 }) / n as f32);
            }
        }
        stats.mean_reward = self.rewards.iter().sum::<f32>() / n as f32;
        self.net.backward(&self.params, input, &mut self.cache, &self.d_out, &mut self.grads, None);
        self.adam.update(&mut self.params, &self.grads);
        (&self.rewards, stats)
    }

    /// Scores the batch without training: pseudo-rewards max(log q(z|s), `log_q_min`) − log p(z),
    /// with the loss and accuracy q would have on it (mode `retrain`).
    pub fn score_frozen(&mut self, obs: &[f32], skills: &[u16], log_q_min: f32) -> (&[f32], DiscStats) {
        let n = skills.len();
        let input = Input { dense: MatRef::from_column_major_slice(obs, self.net.dense_in, n), skills: &[] };
        self.net.forward(&self.params, input, &mut self.cache);
        self.rewards.clear();
        let mut stats = DiscStats::default();
        let log_p_z = self.log_p_z();
        for (logits, &z) in self.cache.output().chunks_exact(self.num_skills()).zip(skills) {
            let (log_q, best) = log_softmax_at(logits, z as usize);
            stats.loss -= log_q / n as f32;
            stats.accuracy += (best == z as usize) as u8 as f32 / n as f32;
            self.rewards.push(log_q.max(log_q_min) - log_p_z);
        }
        stats.mean_reward = self.rewards.iter().sum::<f32>() / n as f32;
        (&self.rewards, stats)
    }

    /// Pseudo-rewards log q(z|s) − log p(z) of a batch of observations (obs_dim × B) and skills;
    /// `hits[b]` is whether q's most likely skill is the true one.
    pub fn rewards(&self, obs: &[f32], skills: &[u16], cache: &mut Cache, out: &mut Vec<f32>, hits: &mut Vec<bool>) {
        let n = skills.len();
        let input = Input { dense: MatRef::from_column_major_slice(obs, self.net.dense_in, n), skills: &[] };
        self.net.forward(&self.params, input, cache);
        out.clear();
        hits.clear();
        let log_p_z = self.log_p_z();
        for (logits, &z) in cache.output().chunks_exact(self.num_skills()).zip(skills) {
            let (log_q, best) = log_softmax_at(logits, z as usize);
            out.push(log_q - log_p_z);
            hits.push(best == z as usize);
        }
    }
}

/// (log softmax(logits)[z], argmax).
fn log_softmax_at(logits: &[f32], z: usize) -> (f32, usize) {
    let (best, max) =
        logits.iter().enumerate().fold((0, f32::NEG_INFINITY), |m, (k, &l)| if l > m.1 { (k, l) } else { m });
    let sum: f32 = logits.iter().map(|l| (l - max).exp()).sum();
    (logits[z] - max - sum.ln(), best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn log_softmax_by_hand() {
        let (lq, best) = log_softmax_at(&[1.0, 2.0, 0.0], 1);
        let want = 2.0 - (1f32.exp() + 2f32.exp() + 1.0).ln();
        assert!((lq - want).abs() < 1e-6);
        assert_eq!(best, 1);
    }

    #[test]
    fn cross_entropy_gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut d = Discriminator::new(3, 4, &[5], 0.0, &mut rng);
        let obs: Vec<f32> = (0..3 * 6).map(|i| ((i * 7) % 5) as f32 * 0.3 - 0.6).collect();
        let skills = [0u16, 1, 2, 3, 1, 2];
        let loss = |d: &Discriminator, p: &[f32]| {
            let mut c = Cache::default();
            let input = Input { dense: MatRef::from_column_major_slice(&obs, 3, 6), skills: &[] };
            d.net.forward(p, input, &mut c);
            c.output()
                .chunks_exact(4)
                .zip(&skills)
                .map(|(l, &z)| -(log_softmax_at(l, z as usize).0 as f64) / 6.0)
                .sum::<f64>()
        };
        // lr = 0: the update computes gradients but leaves the parameters.
        let params = d.params.clone();
        let (_, stats) = d.update(&obs, &skills);
        assert!((stats.loss as f64 - loss(&d, &params)).abs() < 1e-5);
        let grads = d.grads.clone();
        common::gradcheck::check_grads("disc", &grads, &mut params.clone(), &mut |p| loss(&d, p));
    }

    #[test]
    fn frozen_scores_clamp_log_q_and_leave_the_parameters() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mut d = Discriminator::new(1, 2, &[], 1e-3, &mut rng);
        // Logits = (w0·x + b0, w1·x + b1) with w = (10, −10), b = 0: at x = 1, log q(1|s) ≈ −20.
        d.params.copy_from_slice(&[10.0, -10.0, 0.0, 0.0]);
        let before = d.params.clone();
        let (r, stats) = d.score_frozen(&[1.0, 1.0], &[0, 1], -8.0);
        let log2 = 2f32.ln();
        assert!((r[0] - (0.0 + log2)).abs() < 1e-6, "{r:?}"); // log q(0|s) ≈ −2e-9
        assert!((r[1] - (-8.0 + log2)).abs() < 1e-6, "{r:?}"); // clamped from ≈ −20
        assert_eq!(stats.accuracy, 0.5);
        assert_eq!(d.params, before);
    }

    #[test]
    fn pseudo_reward_is_log_q_minus_log_p() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let mut d = Discriminator::new(2, 5, &[4], 1e-3, &mut rng);
        d.params.fill(0.0); // uniform q(z|s) = 1/5: the reward is log(1/5) − log(1/5) = 0
        let mut out = Vec::new();
        d.rewards(&[0.5, -0.5, 1.0, 2.0], &[0, 4], &mut Cache::default(), &mut out, &mut Vec::new());
        assert_eq!(out.len(), 2);
        assert!(out.iter().all(|r| r.abs() < 1e-6), "{out:?}");
        let (r, stats) = d.update(&[0.5, -0.5, 1.0, 2.0], &[0, 4]);
        assert!(r.iter().all(|r| r.abs() < 1e-6));
        assert!((stats.loss - 5f32.ln()).abs() < 1e-6);
    }
}
