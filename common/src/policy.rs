//! The skill-conditioned GMM policy as the actors run it: input obs ++ one-hot(skill), an MLP,
//! the GMM head, tanh. Batched over environments; parameters are one flat slice.

use faer::MatRef;
use rand::Rng;

use crate::gmm::{Gmm, squash};
use crate::nn::{Cache, Input, Mlp};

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
}
