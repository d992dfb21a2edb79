//! The skill-conditioned GMM policy as the actors run it: input obs ++ one-hot(skill), an MLP,
//! the GMM head, tanh. Batched over environments; parameters are one flat slice. Its deterministic
//! action, as DIAYN's reference code and the thesis's take it, is chosen by a critic (`act_greedy`).

use faer::MatRef;
use rand::Rng;

use crate::nets::gmm::{Gmm, squash};
use crate::nets::nn::{Cache, Input, Mlp};

/// Q networks over [s; a] (and the skill) that choose the deterministic action; the minimum over
/// them scores each candidate, as SAC's policy objective does.
#[derive(Clone, Copy, Debug)]
pub struct Critic<'a> {
    pub net: &'a Mlp,
    pub params: &'a [Vec<f32>],
}

/// Buffers of `PolicyShape::act_greedy`.
#[derive(Default)]
pub struct GreedyScratch {
    candidates: Vec<f32>,
    skills: Vec<u16>,
    q: Cache,
    q_min: Vec<f32>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PolicyShape {
    pub net: Mlp,
    pub gmm: Gmm,
}

impl PolicyShape {
    pub fn new(obs_dim: usize, num_skills: usize, act_dim: usize, hidden: &[usize], components: usize) -> Self {
        let gmm = Gmm::new(components, act_dim);
        PolicyShape { net: Mlp::new(obs_dim, num_skills, hidden, gmm.out_dim()), gmm }
    }

    /// The same shape with log σ read as `log_std` says.
    pub fn with_log_std(self, log_std: crate::nets::gmm::LogStd) -> Self {
        PolicyShape { gmm: self.gmm.with_log_std(log_std), ..self }
    }

    pub fn obs_dim(&self) -> usize {
        self.net.dense_in
    }

    pub fn act_dim(&self) -> usize {
        self.gmm.act_dim
    }

    pub fn num_params(&self) -> usize {
        self.net.num_params()
    }

    /// Actions for a batch of observations (obs_dim × B column-major) and their skills, written to
    /// `actions` (act_dim × B): sampled from the policy, or, if `deterministic`, the tanh of the
    /// heaviest component's mean (the evaluation action).
    #[allow(clippy::too_many_arguments)]
    pub fn act(
        &self,
        params: &[f32],
        obs: &[f32],
        skills: &[u16],
        deterministic: bool,
        rng: &mut impl Rng,
        cache: &mut Cache,
        actions: &mut [f32],
    ) {
        let batch = obs.len() / self.obs_dim();
        let input = Input { dense: MatRef::from_column_major_slice(obs, self.obs_dim(), batch), skills };
        self.net.forward(params, input, cache);
        let a_dim = self.act_dim();
        let mut x = [0f32; 32];
        let x = &mut x[..a_dim];
        for (out, a) in cache.output().chunks_exact(self.gmm.out_dim()).zip(actions.chunks_exact_mut(a_dim)) {
            if deterministic {
                self.gmm.mode(out, x);
            } else {
                self.gmm.sample(out, rng, x);
            }
            squash(x, a);
        }
    }

    /// The deterministic action of haarnoja/sac (`sac/policies/gmm.py`) and CLAD-pytorch
    /// (`policies/gmm_policy.py`, `get_actions`): of the K component means, the tanh the critic
    /// values most, all candidates of the batch in one forward pass per Q network. With K = 1 or
    /// no critic: the tanh of the heaviest component's mean (`act` with `deterministic`).
    #[allow(clippy::too_many_arguments)]
    pub fn act_greedy(
        &self,
        params: &[f32],
        obs: &[f32],
        skills: &[u16],
        critic: Option<Critic>,
        cache: &mut Cache,
        scratch: &mut GreedyScratch,
        actions: &mut [f32],
    ) {
        let (o, a, k) = (self.obs_dim(), self.act_dim(), self.gmm.k);
        let batch = obs.len() / o;
        let input = Input { dense: MatRef::from_column_major_slice(obs, o, batch), skills };
        self.net.forward(params, input, cache);
        let out_dim = self.gmm.out_dim();
        let Some(critic) = critic.filter(|_| k > 1) else {
            let mut x = [0f32; 32];
            for (out, act) in cache.output().chunks_exact(out_dim).zip(actions.chunks_exact_mut(a)) {
                self.gmm.mode(out, &mut x[..a]);
                squash(&x[..a], act);
            }
            return;
        };
        let s = &mut *scratch;
        s.candidates.clear();
        s.skills.clear();
        for b in 0..batch {
            let out = &cache.output()[b * out_dim..][..out_dim];
            for c in 0..k {
                s.candidates.extend_from_slice(&obs[b * o..][..o]);
                s.candidates.extend(self.gmm.mu(out, c).iter().map(|m| m.tanh()));
                s.skills.push(skills[b]);
            }
        }
        s.q_min.clear();
        s.q_min.resize(batch * k, f32::INFINITY);
        let q_in = Input { dense: MatRef::from_column_major_slice(&s.candidates, o + a, batch * k), skills: &s.skills };
        for p in critic.params {
            critic.net.forward(p, q_in, &mut s.q);
            for (m, q) in s.q_min.iter_mut().zip(s.q.output()) {
                *m = m.min(*q);
            }
        }
        for (b, act) in actions.chunks_exact_mut(a).enumerate().take(batch) {
            let qs = &s.q_min[b * k..][..k];
            let best = (0..k).fold(0, |best, c| if qs[c] > qs[best] { c } else { best });
            act.copy_from_slice(&s.candidates[(b * k + best) * (o + a) + o..][..a]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn greedy_action_is_the_component_mean_the_critic_values_most() {
        let (o, a, k, skills, n) = (3, 2, 3, 4, 40);
        let policy = PolicyShape::new(o, skills, a, &[16], k);
        let q = Mlp::new(o + a, skills, &[16], 1);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut params = vec![0.0; policy.num_params()];
        policy.net.init(&mut params, &mut rng);
        let qs: Vec<Vec<f32>> = (0..2)
            .map(|_| {
                let mut p = vec![0.0; q.num_params()];
                q.init(&mut p, &mut rng);
                p
            })
            .collect();
        let obs: Vec<f32> = (0..n * o).map(|i| ((i * 37 % 11) as f32 - 5.0) * 0.3).collect();
        let z: Vec<u16> = (0..n).map(|i| (i % skills) as u16).collect();
        let (mut cache, mut scratch) = (Cache::default(), GreedyScratch::default());
        let mut greedy = vec![0.0; n * a];
        let critic = Critic { net: &q, params: &qs };
        policy.act_greedy(&params, &obs, &z, Some(critic), &mut cache, &mut scratch, &mut greedy);
        let mut heaviest = vec![0.0; n * a];
        policy.act_greedy(&params, &obs, &z, None, &mut cache, &mut scratch, &mut heaviest);
        let mut via_act = vec![0.0; n * a];
        policy.act(&params, &obs, &z, true, &mut rng, &mut cache, &mut via_act);
        assert_eq!(heaviest, via_act, "no critic: the heaviest component, as `act`");

        // Each sample on its own: min over the Q's of every candidate tanh(μ_c), the best one taken.
        let one = |net: &Mlp, p: &[f32], x: &[f32], zi: u16| {
            let mut c = Cache::default();
            net.forward(p, Input { dense: MatRef::from_column_major_slice(x, x.len(), 1), skills: &[zi] }, &mut c);
            c.output().to_vec()
        };
        let mut differs = 0;
        for b in 0..n {
            let out = one(&policy.net, &params, &obs[b * o..][..o], z[b]);
            let value = |act: &[f32]| {
                let sa: Vec<f32> = obs[b * o..][..o].iter().chain(act).copied().collect();
                qs.iter().map(|p| one(&q, p, &sa, z[b])[0]).fold(f32::INFINITY, f32::min)
            };
            let candidates: Vec<Vec<f32>> =
                (0..k).map(|c| policy.gmm.mu(&out, c).iter().map(|m| m.tanh()).collect()).collect();
            let best = candidates.iter().map(|c| value(c)).fold(f32::NEG_INFINITY, f32::max);
            let chosen = &greedy[b * a..][..a];
            assert!(candidates.iter().any(|c| c.as_slice() == chosen), "sample {b}: not a component mean");
            assert!((value(chosen) - best).abs() < 1e-5, "sample {b}: {} < {best}", value(chosen));
            differs += (chosen != &heaviest[b * a..][..a]) as usize;
        }
        assert!(differs > 0, "the critic changes some choices");
    }
}
