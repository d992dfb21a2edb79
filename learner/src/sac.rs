//! Soft Actor-Critic v1 as DIAYN used it (haarnoja/sac): a GMM policy, Q network(s), a V network
//! and its Polyak target.
//!
//! One update, in the order of the math (all losses use the parameters from before the update,
//! as the reference's single TensorFlow step does):
//! 1. critic: y = r + γ(1 − d)·V_target(s'),  L_Q = ½·mean((Q(s, a) − y)²) for each Q
//! 2. actor:  a ~ π(·|s) (no reparameterisation), log π with the tanh correction,
//!    q_new = min_i Q_i(s, a),  L_V = ½·mean((V(s) − (q_new − α log π))²)
//!    L_π = mean(log π · sg(α log π − q_new + V(s))) + reg    (likelihood-ratio, the default)
//!    or L_π = mean(α log π − Q(s, ã)) + reg with ã reparameterised (option)
//! 3. Adam on every network, then V_target ← (1 − τ)·V_target + τ·V.
//!
//! The critic and actor halves only read shared parameters, so with 2 threads they run at once
//! and give bit-identical results to 1 thread.

use common::config::{PolicyLoss, SacConfig};
use common::gmm::{squash, squash_correction_grad};
use common::nn::{Adam, Cache, Input, Mlp, polyak};
use common::policy::PolicyShape;
use faer::{MatMut, MatRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::replay::Batch;

/// Network shapes and parameters: what a checkpoint stores and an actor receives.
#[derive(Clone, Debug, PartialEq)]
pub struct SacNets {
    pub policy: PolicyShape,
    pub policy_params: Vec<f32>,
    pub q: Mlp,
    pub q_params: Vec<Vec<f32>>,
    pub v: Mlp,
    pub v_params: Vec<f32>,
    pub v_target_params: Vec<f32>,
}

impl SacNets {
    pub fn new(cfg: &SacConfig, obs_dim: usize, act_dim: usize, num_skills: usize, rng: &mut ChaCha8Rng) -> Self {
        let policy = PolicyShape::new(obs_dim, num_skills, act_dim, &cfg.hidden, cfg.components);
        let q = Mlp::new(obs_dim + act_dim, num_skills, &cfg.hidden, 1);
        let v = Mlp::new(obs_dim, num_skills, &cfg.hidden, 1);
        let init = |net: &Mlp, rng: &mut ChaCha8Rng| {
            let mut p = vec![0.0; net.num_params()];
            net.init(&mut p, rng);
            p
        };
        let policy_params = init(&policy.net, rng);
        let q_params = (0..cfg.q_nets).map(|_| init(&q, rng)).collect();
        let v_params = init(&v, rng);
        SacNets { v_target_params: v_params.clone(), policy, policy_params, q, q_params, v, v_params }
    }
}

/// Adam state of every network.
#[derive(Clone, Debug, PartialEq)]
pub struct SacOptimizers {
    pub policy: Adam,
    pub q: Vec<Adam>,
    pub v: Adam,
}

impl SacOptimizers {
    pub fn new(nets: &SacNets, lr: f32) -> Self {
        SacOptimizers {
            policy: Adam::new(nets.policy_params.len(), lr),
            q: nets.q_params.iter().map(|p| Adam::new(p.len(), lr)).collect(),
            v: Adam::new(nets.v_params.len(), lr),
        }
    }
}

/// Means over the minibatch of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SacLosses {
    pub q_loss: f32,
    pub v_loss: f32,
    pub policy_loss: f32,
    /// −mean log π: a one-sample estimate of the policy's entropy.
    pub entropy: f32,
    pub q_mean: f32,
    pub v_mean: f32,
}

/// Buffers of the critic half.
#[derive(Default)]
struct CriticWork {
    v_target: Cache,
    q: Vec<Cache>,
    targets: Vec<f32>,
    d_out: Vec<f32>,
    grads: Vec<Vec<f32>>,
}

/// Buffers of the actor half.
struct ActorWork {
    rng: ChaCha8Rng,
    pi: Cache,
    q_new: Vec<Cache>,
    v: Cache,
    x: Vec<f32>,
    comps: Vec<usize>,
    obs_act_new: Vec<f32>,
    log_pi: Vec<f32>,
    g_logp: Vec<f32>,
    gx_logp: Vec<f32>,
    q_min: Vec<f32>,
    q_argmin: Vec<usize>,
    d_pi: Vec<f32>,
    d_v: Vec<f32>,
    d_q: Vec<f32>,
    d_q_input: Vec<f32>,
    q_scratch_grads: Vec<f32>,
    pi_grads: Vec<f32>,
    v_grads: Vec<f32>,
}

pub struct Sac {
    pub cfg: SacConfig,
    pub nets: SacNets,
    pub opt: SacOptimizers,
    critic: CriticWork,
    actor: ActorWork,
}

impl Sac {
    pub fn new(cfg: &SacConfig, nets: SacNets, opt: SacOptimizers, seed: u64) -> Self {
        let critic = CriticWork {
            q: vec![Cache::default(); nets.q_params.len()],
            grads: nets.q_params.iter().map(|p| vec![0.0; p.len()]).collect(),
            ..Default::default()
        };
        let actor = ActorWork {
            rng: ChaCha8Rng::seed_from_u64(seed),
            pi: Cache::default(),
            q_new: vec![Cache::default(); nets.q_params.len()],
            v: Cache::default(),
            x: Vec::new(),
            comps: Vec::new(),
            obs_act_new: Vec::new(),
            log_pi: Vec::new(),
            g_logp: Vec::new(),
            gx_logp: Vec::new(),
            q_min: Vec::new(),
            q_argmin: Vec::new(),
            d_pi: Vec::new(),
            d_v: Vec::new(),
            d_q: Vec::new(),
            d_q_input: Vec::new(),
            q_scratch_grads: vec![0.0; nets.q.num_params()],
            pi_grads: vec![0.0; nets.policy_params.len()],
            v_grads: vec![0.0; nets.v_params.len()],
        };
        Sac { cfg: cfg.clone(), nets, opt, critic, actor }
    }

    /// One gradient step of Q, V and the policy on `batch`, with `rewards` (one per sample).
    /// `rewards` is produced on the critic's thread, so a discriminator can compute it there.
    pub fn update<'r>(
        &mut self,
        batch: &Batch,
        rewards: impl FnOnce() -> &'r [f32] + Send,
        pool: Option<&rayon::ThreadPool>,
    ) -> SacLosses {
        let Sac { cfg, nets, opt, critic, actor } = self;
        let (critic_side, mut actor_side) =
            (|| critic.grads(cfg, nets, batch, rewards()), || actor.grads(cfg, nets, batch));
        let ((q_loss, q_mean), mut losses) = match pool {
            Some(pool) => pool.join(critic_side, actor_side),
            None => (critic_side(), actor_side()),
        };
        losses.q_loss = q_loss;
        losses.q_mean = q_mean;

        let SacNets { policy_params, q_params, v_params, v_target_params, .. } = nets;
        let mut apply_critic = || {
            for ((p, adam), g) in q_params.iter_mut().zip(&mut opt.q).zip(&critic.grads) {
                adam.update(p, g);
            }
        };
        let mut apply_actor = || {
            opt.policy.update(policy_params, &actor.pi_grads);
            opt.v.update(v_params, &actor.v_grads);
            polyak(v_target_params, v_params, cfg.tau);
        };
        match pool {
            Some(pool) => {
                pool.join(apply_critic, apply_actor);
            }
            None => {
                apply_critic();
                apply_actor();
            }
        }
        losses
    }
}

fn input<'a>(dense: &'a [f32], rows: usize, skills: &'a [u16]) -> Input<'a> {
    Input { dense: MatRef::from_column_major_slice(dense, rows, skills.len()), skills }
}

impl CriticWork {
    /// Q gradients into `self.grads`; returns (L_Q summed over Q nets, mean Q of the first).
    fn grads(&mut self, cfg: &SacConfig, nets: &SacNets, batch: &Batch, rewards: &[f32]) -> (f32, f32) {
        let n = batch.len();
        let (o, a) = (batch.obs_dim, batch.act_dim);
        nets.v.forward(&nets.v_target_params, input(&batch.next_obs, o, &batch.skills), &mut self.v_target);
        self.targets.clear();
        for ((r, d), v) in rewards.iter().zip(&batch.dones).zip(self.v_target.output()) {
            self.targets.push(r + cfg.gamma * (1.0 - d) * v);
        }
        let (mut loss, mut q_mean) = (0.0, 0.0);
        for (i, (params, cache)) in nets.q_params.iter().zip(&mut self.q).enumerate() {
            let inp = input(&batch.obs_act, o + a, &batch.skills);
            nets.q.forward(params, inp, cache);
            self.d_out.clear();
            for (q, y) in cache.output().iter().zip(&self.targets) {
                loss += 0.5 * (q - y) * (q - y) / n as f32;
                self.d_out.push((q - y) / n as f32);
            }
            if i == 0 {
                q_mean = cache.output().iter().sum::<f32>() / n as f32;
            }
            nets.q.backward(params, inp, cache, &self.d_out, &mut self.grads[i], None);
        }
        (loss, q_mean)
    }
}

impl ActorWork {
    /// Policy and V gradients into `pi_grads` and `v_grads`.
    fn grads(&mut self, cfg: &SacConfig, nets: &SacNets, batch: &Batch) -> SacLosses {
        let n = batch.len();
        let (o, a) = (batch.obs_dim, batch.act_dim);
        let gmm = nets.policy.gmm;
        let out_dim = gmm.out_dim();
        let obs_in = input(&batch.obs, o, &batch.skills);

        // Sample a ~ π(·|s) and score it.
        nets.policy.net.forward(&nets.policy_params, obs_in, &mut self.pi);
        self.x.resize(n * a, 0.0);
        self.comps.resize(n, 0);
        self.g_logp.resize(n * out_dim, 0.0);
        self.gx_logp.resize(n * a, 0.0);
        self.log_pi.clear();
        self.obs_act_new.clear();
        let mut act = [0f32; 32];
        let act = &mut act[..a];
        for b in 0..n {
            let out = &self.pi.output()[b * out_dim..][..out_dim];
            let x = &mut self.x[b * a..][..a];
            self.comps[b] = gmm.sample(out, &mut self.rng, x);
            let corr = squash(x, act);
            let g = &mut self.g_logp[b * out_dim..][..out_dim];
            let gx = &mut self.gx_logp[b * a..][..a];
            let log_p = gmm.log_prob(out, x, Some(g), Some(gx));
            self.log_pi.push(log_p - corr);
            self.obs_act_new.extend_from_slice(&batch.obs[b * o..][..o]);
            self.obs_act_new.extend_from_slice(act);
        }

        // q_new = min_i Q_i(s, a_new), V(s).
        let new_in = input(&self.obs_act_new, o + a, &batch.skills);
        for (params, cache) in nets.q_params.iter().zip(&mut self.q_new) {
            nets.q.forward(params, new_in, cache);
        }
        self.q_min.clear();
        self.q_argmin.clear();
        for b in 0..n {
            let (i, q) = self
                .q_new
                .iter()
                .map(|c| c.output()[b])
                .enumerate()
                .fold((0, f32::INFINITY), |m, (i, q)| if q < m.1 { (i, q) } else { m });
            self.q_min.push(q);
            self.q_argmin.push(i);
        }
        nets.v.forward(&nets.v_params, obs_in, &mut self.v);

        // V loss.
        let alpha = cfg.alpha;
        let mut losses = SacLosses::default();
        self.d_v.clear();
        for b in 0..n {
            let err = self.v.output()[b] - (self.q_min[b] - alpha * self.log_pi[b]);
            losses.v_loss += 0.5 * err * err / n as f32;
            self.d_v.push(err / n as f32);
        }

        // Policy loss.
        self.d_pi.clear();
        self.d_pi.resize(n * out_dim, 0.0);
        match cfg.policy_loss {
            PolicyLoss::LikelihoodRatio => {
                for b in 0..n {
                    let adv = alpha * self.log_pi[b] - self.q_min[b] + self.v.output()[b];
                    losses.policy_loss += self.log_pi[b] * adv / n as f32;
                    let scale = adv / n as f32;
                    let d = &mut self.d_pi[b * out_dim..][..out_dim];
                    for (d, g) in d.iter_mut().zip(&self.g_logp[b * out_dim..][..out_dim]) {
                        *d = scale * g;
                    }
                }
            }
            PolicyLoss::Reparameterized => self.reparameterized_grads(cfg, nets, batch, &mut losses),
        }
        let reg_scale = cfg.reg / (n * gmm.k * a) as f32;
        let mut reg = 0.0;
        for b in 0..n {
            let out = &self.pi.output()[b * out_dim..][..out_dim];
            reg += gmm.reg(out, reg_scale, Some(&mut self.d_pi[b * out_dim..][..out_dim]));
        }
        losses.policy_loss += reg * reg_scale;

        let pi_cache = &mut self.pi;
        nets.policy.net.backward(&nets.policy_params, obs_in, pi_cache, &self.d_pi, &mut self.pi_grads, None);
        nets.v.backward(&nets.v_params, obs_in, &mut self.v, &self.d_v, &mut self.v_grads, None);

        losses.entropy = -self.log_pi.iter().sum::<f32>() / n as f32;
        losses.v_mean = self.v.output().iter().sum::<f32>() / n as f32;
        losses
    }

    /// d/d(policy output) of mean(α log π(ã) − min_i Q_i(s, ã)), ã = tanh(μ_c + σ_c ε).
    fn reparameterized_grads(&mut self, cfg: &SacConfig, nets: &SacNets, batch: &Batch, losses: &mut SacLosses) {
        let n = batch.len();
        let (o, a) = (batch.obs_dim, batch.act_dim);
        let gmm = nets.policy.gmm;
        let out_dim = gmm.out_dim();
        let alpha = cfg.alpha;
        // dQ/da through each sample's minimising Q network.
        self.d_q_input.resize((o + a) * n, 0.0);
        let mut dq_da = vec![0f32; n * a];
        let new_in = input(&self.obs_act_new, o + a, &batch.skills);
        for (i, (params, cache)) in nets.q_params.iter().zip(&mut self.q_new).enumerate() {
            self.d_q.clear();
            self.d_q.extend(self.q_argmin.iter().map(|&m| if m == i { 1.0 } else { 0.0 }));
            let d_in = MatMut::from_column_major_slice_mut(&mut self.d_q_input, o + a, n);
            nets.q.backward(params, new_in, cache, &self.d_q, &mut self.q_scratch_grads, Some(d_in));
            for b in 0..n {
                if self.q_argmin[b] == i {
                    dq_da[b * a..][..a].copy_from_slice(&self.d_q_input[b * (o + a) + o..][..a]);
                }
            }
        }
        let s = 2 * a + 1;
        for b in 0..n {
            losses.policy_loss += (alpha * self.log_pi[b] - self.q_min[b]) / n as f32;
            let out = &self.pi.output()[b * out_dim..][..out_dim];
            let x = &self.x[b * a..][..a];
            let act = &self.obs_act_new[b * (o + a) + o..][..a];
            // dL/dx = α·d log π/dx − dQ/da ⊙ (1 − a²)
            let mut dx = self.gx_logp[b * a..][..a].to_vec();
            squash_correction_grad(act, &mut dx);
            for j in 0..a {
                dx[j] = (alpha * dx[j] - dq_da[b * a + j] * (1.0 - act[j] * act[j])) / n as f32;
            }
            let d = &mut self.d_pi[b * out_dim..][..out_dim];
            for (d, g) in d.iter_mut().zip(&self.g_logp[b * out_dim..][..out_dim]) {
                *d = alpha * g / n as f32;
            }
            // x = μ_c + e^{log σ_c}·ε: dx/dμ_c = 1, dx/d log σ_c = x − μ_c (inside the clip).
            let c = self.comps[b];
            for j in 0..a {
                let mu = out[c * s + 1 + j];
                let raw_ls = out[c * s + 1 + a + j];
                d[c * s + 1 + j] += dx[j];
                if raw_ls > common::gmm::LOG_STD_MIN && raw_ls < common::gmm::LOG_STD_MAX {
                    d[c * s + 1 + a + j] += dx[j] * (x[j] - mu);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::ReplayBuffer;
    use common::gradcheck::check_grads;
    use common::wire::Transition;
    use rand::RngExt;

    const O: usize = 3;
    const A: usize = 2;
    const SKILLS: usize = 2;
    const N: usize = 5;

    fn setup(policy_loss: PolicyLoss, q_nets: usize) -> (Sac, Batch, Vec<f32>) {
        let cfg = SacConfig {
            hidden: vec![6, 5],
            components: 2,
            q_nets,
            batch_size: N,
            alpha: 0.3,
            reg: 0.1,
            policy_loss,
            ..SacConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let nets = SacNets::new(&cfg, O, A, SKILLS, &mut rng);
        let opt = SacOptimizers::new(&nets, 0.0);
        let mut sac = Sac::new(&cfg, nets, opt, 12);
        // Distinct target V so the critic test sees a real bootstrap term.
        for p in &mut sac.nets.v_target_params {
            *p += 0.05;
        }
        let mut replay = ReplayBuffer::new(O, A, 100);
        for k in 0..20 {
            let mut t = Transition { skill: k % 2, terminated: (k % 3 == 0) as u8, ..Default::default() };
            for v in t.obs[..O].iter_mut().chain(&mut t.next_obs[..O]).chain(&mut t.action[..A]) {
                *v = rng.random_range(-1.0..1.0);
            }
            replay.insert(&t);
        }
        let mut batch = Batch::default();
        replay.sample(N, &mut rng, &mut batch);
        let rewards = (0..N).map(|b| b as f32 * 0.3 - 0.5).collect();
        (sac, batch, rewards)
    }

    fn forward(net: &Mlp, params: &[f32], dense: &[f32], rows: usize, skills: &[u16]) -> Vec<f32> {
        let mut c = Cache::default();
        net.forward(params, input(dense, rows, skills), &mut c);
        c.output().to_vec()
    }

    #[test]
    fn q_loss_gradient_matches_finite_differences() {
        for q_nets in [1, 2] {
            let (mut sac, batch, rewards) = setup(PolicyLoss::LikelihoodRatio, q_nets);
            let (loss, _) = sac.critic.grads(&sac.cfg, &sac.nets, &batch, &rewards);
            let nets = &sac.nets;
            let vt = forward(&nets.v, &nets.v_target_params, &batch.next_obs, O, &batch.skills);
            let y: Vec<f32> = (0..N).map(|b| rewards[b] + 0.99 * (1.0 - batch.dones[b]) * vt[b]).collect();
            let q_loss = |p: &[f32]| {
                let q = forward(&nets.q, p, &batch.obs_act, O + A, &batch.skills);
                q.iter().zip(&y).map(|(q, y)| 0.5 * ((q - y) as f64).powi(2) / N as f64).sum::<f64>()
            };
            let total: f64 = nets.q_params.iter().map(|p| q_loss(p)).sum();
            assert!((total - loss as f64).abs() < 1e-5);
            for (i, g) in sac.critic.grads.iter().enumerate() {
                check_grads(&format!("q{i}"), g, &mut nets.q_params[i].clone(), &mut |p| q_loss(p));
            }
        }
    }

    /// Policy output, per-sample log π at fixed x, for given policy params.
    fn log_pi_at(nets: &SacNets, params: &[f32], batch: &Batch, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let out = forward(&nets.policy.net, params, &batch.obs, O, &batch.skills);
        let gmm = nets.policy.gmm;
        let mut a = [0f32; A];
        let lp = (0..N)
            .map(|b| {
                let xb = &x[b * A..][..A];
                let corr = squash(xb, &mut a);
                gmm.log_prob(&out[b * gmm.out_dim()..][..gmm.out_dim()], xb, None, None) - corr
            })
            .collect();
        (out, lp)
    }

    fn reg_of(nets: &SacNets, out: &[f32], weight: f32) -> f64 {
        let gmm = nets.policy.gmm;
        let per: f32 = out.chunks_exact(gmm.out_dim()).map(|o| gmm.reg(o, 0.0, None)).sum();
        (weight * per / (N * gmm.k * A) as f32) as f64
    }

    #[test]
    fn v_and_likelihood_ratio_policy_gradients_match_finite_differences() {
        let (mut sac, batch, _) = setup(PolicyLoss::LikelihoodRatio, 2);
        let losses = sac.actor.grads(&sac.cfg, &sac.nets, &batch);
        let (nets, actor, alpha) = (&sac.nets, &sac.actor, sac.cfg.alpha);
        let v_targets: Vec<f32> = (0..N).map(|b| actor.q_min[b] - alpha * actor.log_pi[b]).collect();
        let v_loss = |p: &[f32]| {
            let v = forward(&nets.v, p, &batch.obs, O, &batch.skills);
            v.iter().zip(&v_targets).map(|(v, t)| 0.5 * ((v - t) as f64).powi(2) / N as f64).sum::<f64>()
        };
        assert!((v_loss(&nets.v_params) - losses.v_loss as f64).abs() < 1e-5);
        check_grads("v", &actor.v_grads, &mut nets.v_params.clone(), &mut |p| v_loss(p));

        // Surrogate: mean(log π(x; θ) · adv) + reg with x and adv held fixed.
        let v = actor.v.output();
        let adv: Vec<f32> = (0..N).map(|b| alpha * actor.log_pi[b] - actor.q_min[b] + v[b]).collect();
        let pi_loss = |p: &[f32]| {
            let (out, lp) = log_pi_at(nets, p, &batch, &actor.x);
            lp.iter().zip(&adv).map(|(l, a)| (l * a) as f64 / N as f64).sum::<f64>() + reg_of(nets, &out, sac.cfg.reg)
        };
        assert!((pi_loss(&nets.policy_params) - losses.policy_loss as f64).abs() < 1e-5);
        check_grads("policy", &actor.pi_grads, &mut nets.policy_params.clone(), &mut |p| pi_loss(p));
    }

    #[test]
    fn reparameterized_policy_gradient_matches_finite_differences() {
        let (mut sac, batch, _) = setup(PolicyLoss::Reparameterized, 1);
        let losses = sac.actor.grads(&sac.cfg, &sac.nets, &batch);
        let (nets, actor, alpha) = (&sac.nets, &sac.actor, sac.cfg.alpha);
        let gmm = nets.policy.gmm;
        let (s, od) = (2 * A + 1, gmm.out_dim());
        // Recover each sample's noise ε from x = μ_c + σ_c ε.
        let out0 = forward(&nets.policy.net, &nets.policy_params, &batch.obs, O, &batch.skills);
        let eps: Vec<f32> = (0..N * A)
            .map(|i| {
                let (b, j) = (i / A, i % A);
                let c = actor.comps[b];
                let o = &out0[b * od..];
                (actor.x[i] - o[c * s + 1 + j]) / o[c * s + 1 + A + j].clamp(-5.0, 2.0).exp()
            })
            .collect();
        let loss = |p: &[f32]| {
            let out = forward(&nets.policy.net, p, &batch.obs, O, &batch.skills);
            let x: Vec<f32> = (0..N * A)
                .map(|i| {
                    let (b, j) = (i / A, i % A);
                    let (c, o) = (actor.comps[b], &out[b * od..]);
                    o[c * s + 1 + j] + o[c * s + 1 + A + j].clamp(-5.0, 2.0).exp() * eps[i]
                })
                .collect();
            let (_, lp) = log_pi_at(nets, p, &batch, &x);
            let mut sa = Vec::new();
            for b in 0..N {
                sa.extend_from_slice(&batch.obs[b * O..][..O]);
                sa.extend(x[b * A..][..A].iter().map(|v| v.tanh()));
            }
            let q = forward(&nets.q, &nets.q_params[0], &sa, O + A, &batch.skills);
            (0..N).map(|b| (alpha * lp[b] - q[b]) as f64 / N as f64).sum::<f64>() + reg_of(nets, &out, sac.cfg.reg)
        };
        assert!((loss(&nets.policy_params) - losses.policy_loss as f64).abs() < 1e-4);
        check_grads("policy", &actor.pi_grads, &mut nets.policy_params.clone(), &mut |p| loss(p));
    }

    #[test]
    fn two_threads_give_bit_identical_updates() {
        let run = |threads: usize| {
            let (mut sac, batch, rewards) = setup(PolicyLoss::LikelihoodRatio, 2);
            sac.opt = SacOptimizers::new(&sac.nets, 1e-3);
            let pool = (threads > 1).then(|| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap());
            let losses: Vec<SacLosses> = (0..5).map(|_| sac.update(&batch, || &rewards, pool.as_ref())).collect();
            (losses, sac.nets)
        };
        let (l1, n1) = run(1);
        let (l2, n2) = run(2);
        assert_eq!(l1, l2);
        assert_eq!(n1, n2);
        assert_ne!(n1.policy_params, setup(PolicyLoss::LikelihoodRatio, 2).0.nets.policy_params);
    }
}
