//! DIAYN's discriminator q(z|s): an MLP on the raw observation with a softmax over skills,
//! trained by cross-entropy on the executed skill. Its pseudo-reward is log q(z|s) − log p(z)
//! with uniform p(z), scored on s_t — the state the action was taken in — as DIAYN's reference
//! code (haarnoja/sac `diayn.py`) and the thesis's code do (the paper writes s_{t+1}).

use common::nets::nn::{Adam, Cache, Input, Mlp};
use faer::MatRef;
use rand::Rng;

/// Per-update statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DiscStats {
    loss: f32,
    accuracy: f32,
    mean_reward: f32,
}

impl DiscStats {
    /// Each statistic under its metric name.
    pub fn named(&self) -> [(&'static str, f32); 3] {
        use common::metrics::*;
        [(DISC_LOSS, self.loss), (DISC_ACCURACY, self.accuracy), (PSEUDO_REWARD, self.mean_reward)]
    }
}

#[derive(Clone)]
pub struct Discriminator {
    pub(crate) net: Mlp,
    pub(crate) params: Vec<f32>,
    pub(crate) adam: Adam,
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
}

/// One student update's statistics (mode `distill`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StudentStats {
    /// Cross-entropy on the executed skill (hard labels) or KL(teacher ‖ student) (soft labels).
    loss: f32,
    /// Fraction of the batch where the student ranks the executed skill first.
    accuracy: f32,
    /// Fraction where the student's most likely skill is the teacher's.
    agreement: f32,
}

impl StudentStats {
    /// Each statistic under its metric name, for the student of hidden width `width`.
    pub fn named(&self, width: usize) -> [(String, f32); 3] {
        let name = |what| common::metrics::student(width, what);
        [(name("loss"), self.loss), (name("accuracy"), self.accuracy), (name("agreement"), self.agreement)]
    }
}

impl Discriminator {
    /// log q(·|s) for a batch (num_skills × B, column-major) into `out`.
    pub fn log_probabilities(&self, obs: &[f32], cache: &mut Cache, out: &mut Vec<f32>) {
        let n = obs.len() / self.net.dense_in;
        let input = Input { dense: MatRef::from_column_major_slice(obs, self.net.dense_in, n), skills: &[] };
        self.net.forward(&self.params, input, cache);
        out.clear();
        for logits in cache.output().chunks_exact(self.num_skills()) {
            let max = logits.iter().fold(f32::NEG_INFINITY, |m, &l| m.max(l));
            let lse = max + logits.iter().map(|l| (l - max).exp()).sum::<f32>().ln();
            out.extend(logits.iter().map(|l| l - lse));
        }
    }

    /// One distillation step towards a teacher: targets are one-hot(executed skill) (hard) or
    /// the teacher's probabilities `teacher` (soft, num_skills × B). Both losses have the
    /// gradient softmax(logits) − target with respect to the logits.
    pub fn distill_step(&mut self, obs: &[f32], skills: &[u16], teacher: &[f32], soft: bool) -> StudentStats {
        let n = skills.len();
        let s = self.num_skills();
        let input = Input { dense: MatRef::from_column_major_slice(obs, self.net.dense_in, n), skills: &[] };
        self.net.forward(&self.params, input, &mut self.cache);
        self.d_out.clear();
        let mut stats = StudentStats::default();
        for ((logits, &z), p_t) in self.cache.output().chunks_exact(s).zip(skills).zip(teacher.chunks_exact(s)) {
            let (log_q_z, best) = log_softmax_at(logits, z as usize);
            let lse = logits[z as usize] - log_q_z;
            let teacher_best = argmax(p_t);
            stats.accuracy += (best == z as usize) as u8 as f32 / n as f32;
            stats.agreement += (best == teacher_best) as u8 as f32 / n as f32;
            if soft {
                let kl: f32 =
                    p_t.iter().zip(logits).filter(|(p, _)| **p > 0.0).map(|(p, l)| p * (p.ln() - (l - lse))).sum();
                stats.loss += kl / n as f32;
            } else {
                stats.loss -= log_q_z / n as f32;
            }
            for (k, (l, p)) in logits.iter().zip(p_t).enumerate() {
                let target = if soft { *p } else { (k == z as usize) as u8 as f32 };
                self.d_out.push(((l - lse).exp() - target) / n as f32);
            }
        }
        self.net.backward(&self.params, input, &mut self.cache, &self.d_out, &mut self.grads, None);
        self.adam.update(&mut self.params, &self.grads);
        stats
    }
}

pub(crate) fn argmax(v: &[f32]) -> usize {
    v.iter().enumerate().fold((0, f32::NEG_INFINITY), |m, (k, &x)| if x > m.1 { (k, x) } else { m }).0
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
        common::nets::gradcheck::check_grads("disc", &grads, &mut params.clone(), &mut |p| loss(&d, p));
    }

    #[test]
    fn distillation_gradients_match_finite_differences() {
        let obs: Vec<f32> = (0..3 * 6).map(|i| ((i * 7) % 5) as f32 * 0.3 - 0.6).collect();
        let skills = [0u16, 1, 2, 3, 1, 2];
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let teacher = Discriminator::new(3, 4, &[6], 0.0, &mut rng);
        let mut p_t = Vec::new();
        teacher.log_probabilities(&obs, &mut Cache::default(), &mut p_t);
        p_t.iter_mut().for_each(|p| *p = p.exp());
        assert!(p_t.chunks_exact(4).all(|p| (p.iter().sum::<f32>() - 1.0).abs() < 1e-6));
        for soft in [false, true] {
            let mut student = Discriminator::new(3, 4, &[5], 0.0, &mut rng);
            let loss = |d: &Discriminator, params: &[f32]| {
                let mut c = Cache::default();
                let input = Input { dense: MatRef::from_column_major_slice(&obs, 3, 6), skills: &[] };
                d.net.forward(params, input, &mut c);
                let mut total = 0.0f64;
                for ((l, &z), p) in c.output().chunks_exact(4).zip(&skills).zip(p_t.chunks_exact(4)) {
                    total -= if soft {
                        // KL = Σ p (log p − log q); the Σ p log p term has no gradient but is in the loss.
                        (0..4).map(|k| p[k] as f64 * (log_softmax_at(l, k).0 as f64 - (p[k] as f64).ln())).sum::<f64>()
                    } else {
                        log_softmax_at(l, z as usize).0 as f64
                    } / 6.0;
                }
                total
            };
            let params = student.params.clone();
            let stats = student.distill_step(&obs, &skills, &p_t, soft);
            assert!((stats.loss as f64 - loss(&student, &params)).abs() < 1e-5, "soft={soft}");
            let grads = student.grads.clone();
            common::nets::gradcheck::check_grads("student", &grads, &mut params.clone(), &mut |p| loss(&student, p));
        }
    }

    #[test]
    fn a_copy_of_the_teacher_agrees_with_it_everywhere() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let teacher = Discriminator::new(2, 3, &[4], 0.0, &mut rng);
        let mut student = Discriminator::from_params(teacher.net.clone(), teacher.params.clone(), Adam::new(0, 0.0));
        let obs = [0.3, -1.0, 2.0, 0.5, -0.7, 0.1];
        let mut p_t = Vec::new();
        teacher.log_probabilities(&obs, &mut Cache::default(), &mut p_t);
        p_t.iter_mut().for_each(|p| *p = p.exp());
        let stats = student.distill_step(&obs, &[0, 1, 2], &p_t, true);
        assert_eq!(stats.agreement, 1.0);
        assert!(stats.loss.abs() < 1e-6, "KL of identical distributions: {}", stats.loss);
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
        d.log_probabilities(&[0.5, -0.5, 1.0, 2.0], &mut Cache::default(), &mut out);
        assert_eq!(out.len(), 10);
        assert!(out.iter().all(|lq| (lq - d.log_p_z()).abs() < 1e-6), "{out:?}");
        let (r, stats) = d.update(&[0.5, -0.5, 1.0, 2.0], &[0, 4]);
        assert!(r.iter().all(|r| r.abs() < 1e-6));
        assert!((stats.loss - 5f32.ln()).abs() < 1e-6);
    }
}
