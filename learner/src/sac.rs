//! Soft Actor-Critic with a GMM policy head: v1 as DIAYN used it (haarnoja/sac: Q network(s), a V
//! network and its Polyak target) or v2 (twin Q's and their Polyak targets, no V), with a fixed or
//! learned entropy scale α.
//!
//! One update, in the order of the math (all losses use the parameters from before the update,
//! as the reference's single TensorFlow step does):
//! 1. critic: v1: y = r + γ(1 − d)·V_target(s');
//!    v2: y = r + γ(1 − d)·(min_i Q_target_i(s', a') − α log π(a'|s')), a' ~ π(·|s');
//!    L_Q = ½·mean((Q(s, a) − y)²) for each Q
//! 2. actor:  a ~ π(·|s), log π with the tanh correction, q_new = min_i Q_i(s, a),
//!    v1: L_V = ½·mean((V(s) − (q_new − α log π))²)
//!    L_π = mean(log π · sg(α log π − q_new + V(s))) + reg    (likelihood-ratio, v1's default)
//!    or L_π = mean(α log π − Q(s, ã)) + reg with ã reparameterised
//!    α = "auto": L_α = −α·mean(log π + H_target), on log α
//! 3. Adam on every network, then the targets (V or each Q) ← (1 − τ)·target + τ·net.
//!
//! With `policy_every = k`, step 2 runs only on every k-th update, k times in a row (the first
//! beside the critic step, the others after it, on the updated networks), as CleanRL delays it.
//!
//! The critic and actor halves only read shared parameters, so with 2 threads they run at once
//! and give bit-identical results to 1 thread.

use common::config::{Alpha, PolicyLoss, SacConfig, SacForm};
use common::nets::gmm::{squash, squash_correction_grad};
use common::nets::nn::{Adam, Cache, Input, Mlp, polyak};
use common::nets::policy::PolicyShape;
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
    /// v2: the Polyak target of each Q (v1: none).
    pub(crate) q_target_params: Vec<Vec<f32>>,
    pub(crate) v: Mlp,
    /// v1's V and its target (v2: empty).
    pub(crate) v_params: Vec<f32>,
    pub(crate) v_target_params: Vec<f32>,
    /// `alpha = "auto"`: the learned log α (starts at 0, α = 1); unused otherwise.
    pub(crate) log_alpha: f32,
}

impl SacNets {
    pub fn new(cfg: &SacConfig, obs_dim: usize, act_dim: usize, num_skills: usize, rng: &mut ChaCha8Rng) -> Self {
        let policy =
            PolicyShape::new(obs_dim, num_skills, act_dim, &cfg.hidden, cfg.components).with_log_std(cfg.log_std);
        let q = Mlp::new(obs_dim + act_dim, num_skills, &cfg.hidden, 1);
        let v = Mlp::new(obs_dim, num_skills, &cfg.hidden, 1);
        let init = |net: &Mlp, rng: &mut ChaCha8Rng| {
            let mut p = vec![0.0; net.num_params()];
            net.init_as(cfg.init, &mut p, rng);
            p
        };
        let policy_params = init(&policy.net, rng);
        let q_params: Vec<Vec<f32>> = (0..cfg.q_nets).map(|_| init(&q, rng)).collect();
        let (q_target_params, v_params) = match cfg.form {
            SacForm::V1 => (Vec::new(), init(&v, rng)),
            SacForm::V2 => (q_params.clone(), Vec::new()),
        };
        SacNets {
            v_target_params: v_params.clone(),
            policy,
            policy_params,
            q,
            q_params,
            q_target_params,
            v,
            v_params,
            log_alpha: 0.0,
        }
    }

    /// The entropy scale the next update uses.
    pub fn alpha(&self, cfg: &SacConfig) -> f32 {
        match cfg.alpha {
            Alpha::Fixed(a) => a,
            Alpha::Auto => self.log_alpha.exp(),
        }
    }
}

/// Adam state of every network.
#[derive(Clone, Debug, PartialEq)]
pub struct SacOptimizers {
    pub(crate) policy: Adam,
    pub(crate) q: Vec<Adam>,
    pub(crate) v: Adam,
    /// log α's (one value; none unless `alpha = "auto"`).
    pub(crate) alpha: Adam,
}

impl SacOptimizers {
    /// The policy at `cfg.policy_lr()`, the critics and log α at `cfg.lr`.
    pub fn new(nets: &SacNets, cfg: &SacConfig) -> Self {
        let lr = cfg.lr;
        SacOptimizers {
            policy: Adam::new(nets.policy_params.len(), cfg.policy_lr()),
            q: nets.q_params.iter().map(|p| Adam::new(p.len(), lr)).collect(),
            v: Adam::new(nets.v_params.len(), lr),
            alpha: Adam::new(if cfg.alpha == Alpha::Auto { 1 } else { 0 }, lr),
        }
    }
}

/// Means over the minibatch of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SacLosses {
    q_loss: f32,
    v_loss: f32,
    policy_loss: f32,
    /// −mean log π: a one-sample estimate of the policy's entropy.
    entropy: f32,
    q_mean: f32,
    v_mean: f32,
    /// The α this update used.
    alpha: f32,
}

impl SacLosses {
    /// Each statistic under its metric name (CleanRL's where it has one).
    pub fn named(&self) -> [(&'static str, f32); 7] {
        use common::metrics::*;
        [
            (QF_LOSS, self.q_loss),
            (VF_LOSS, self.v_loss),
            (POLICY_LOSS, self.policy_loss),
            (ENTROPY, self.entropy),
            (Q_MEAN, self.q_mean),
            (V_MEAN, self.v_mean),
            (ALPHA, self.alpha),
        ]
    }
}

/// Buffers of the critic half.
struct CriticWork {
    /// v2: samples a' ~ π(·|s').
    rng: ChaCha8Rng,
    v_target: Cache,
    pi_next: Cache,
    next_obs_act: Vec<f32>,
    next_values: Vec<f32>,
    q_next: Vec<Cache>,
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
    /// d L_α / d log α.
    alpha_grad: f32,
}

pub struct Sac {
    cfg: SacConfig,
    pub nets: SacNets,
    pub(crate) opt: SacOptimizers,
    /// Updates taken (decides the policy's turn under `policy_every`); a resumed run sets it.
    pub(crate) updates: u64,
    critic: CriticWork,
    actor: ActorWork,
    /// The actor half's losses from its last turn, reported on the updates between turns.
    last_actor: SacLosses,
}

impl Sac {
    /// The update's random streams (critic half, actor half), for a resumable checkpoint.
    pub fn rngs(&self) -> [ChaCha8Rng; 2] {
        [self.critic.rng.clone(), self.actor.rng.clone()]
    }

    pub fn set_rngs(&mut self, [critic, actor]: [ChaCha8Rng; 2]) {
        (self.critic.rng, self.actor.rng) = (critic, actor);
    }

    pub fn new(cfg: &SacConfig, nets: SacNets, opt: SacOptimizers, seed: u64) -> Self {
        let mut critic_rng = ChaCha8Rng::seed_from_u64(seed);
        critic_rng.set_stream(1);
        let critic = CriticWork {
            rng: critic_rng,
            v_target: Cache::default(),
            pi_next: Cache::default(),
            next_obs_act: Vec::new(),
            next_values: Vec::new(),
            q_next: vec![Cache::default(); nets.q_params.len()],
            q: vec![Cache::default(); nets.q_params.len()],
            targets: Vec::new(),
            d_out: Vec::new(),
            grads: nets.q_params.iter().map(|p| vec![0.0; p.len()]).collect(),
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
            alpha_grad: 0.0,
        };
        Sac { cfg: cfg.clone(), nets, opt, updates: 0, critic, actor, last_actor: SacLosses::default() }
    }

    /// One gradient step of Q, V and the policy on `batch`, with `rewards` (one per sample).
    /// `rewards` is produced on the critic's thread, so a discriminator can compute it there.
    pub fn update<'r>(
        &mut self,
        batch: &Batch,
        rewards: impl FnOnce() -> &'r [f32] + Send,
        pool: Option<&rayon::ThreadPool>,
    ) -> SacLosses {
        self.step(batch, rewards, pool, true)
    }

    /// `update` with the policy (and a learned α) held: only Q and V learn, V toward the
    /// current policy's soft value. Fine-tuning's critic warm-up.
    pub fn update_critics<'r>(
        &mut self,
        batch: &Batch,
        rewards: impl FnOnce() -> &'r [f32] + Send,
        pool: Option<&rayon::ThreadPool>,
    ) -> SacLosses {
        self.step(batch, rewards, pool, false)
    }

    fn step<'r>(
        &mut self,
        batch: &Batch,
        rewards: impl FnOnce() -> &'r [f32] + Send,
        pool: Option<&rayon::ThreadPool>,
        train_policy: bool,
    ) -> SacLosses {
        let Sac { cfg, nets, opt, updates, critic, actor, last_actor } = self;
        let alpha = nets.alpha(cfg);
        // Held policy: every update computes V's gradient (in the actor half), none steps π.
        let actor_turn = !train_policy || updates.is_multiple_of(cfg.policy_every as u64);
        let (critic_side, mut actor_side) = (
            || critic.grads(cfg, nets, batch, rewards(), alpha),
            || actor_turn.then(|| actor.grads(cfg, nets, batch, alpha)),
        );
        let ((q_loss, q_mean), losses) = match pool {
            Some(pool) => pool.join(critic_side, actor_side),
            None => (critic_side(), actor_side()),
        };

        apply(cfg, nets, opt, Some(&*critic), actor_turn.then_some(&*actor), train_policy, pool);
        let mut losses = match losses {
            Some(mut l) => {
                // The delayed policy's other turns, on the updated networks (none while held).
                let turns = if train_policy { cfg.policy_every } else { 1 };
                for _ in 1..turns {
                    l = actor.grads(cfg, nets, batch, nets.alpha(cfg));
                    apply(cfg, nets, opt, None, Some(&*actor), true, None);
                }
                *last_actor = l;
                l
            }
            None => *last_actor,
        };
        polyak(&mut nets.v_target_params, &nets.v_params, cfg.tau);
        for (t, q) in nets.q_target_params.iter_mut().zip(&nets.q_params) {
            polyak(t, q, cfg.tau);
        }
        *updates += 1;
        losses.q_loss = q_loss;
        losses.q_mean = q_mean;
        losses.alpha = alpha;
        losses
    }
}

/// Adam steps from the gradients of the critic half (Q) and of the actor half (policy, V, log α;
/// V alone unless `train_policy`), the two at once on `pool`.
fn apply(
    cfg: &SacConfig,
    nets: &mut SacNets,
    opt: &mut SacOptimizers,
    critic: Option<&CriticWork>,
    actor: Option<&ActorWork>,
    train_policy: bool,
    pool: Option<&rayon::ThreadPool>,
) {
    let SacNets { policy_params, q_params, v_params, log_alpha, .. } = nets;
    let SacOptimizers { policy: opt_policy, q: opt_q, v: opt_v, alpha: opt_alpha } = opt;
    let apply_critic = || {
        if let Some(critic) = critic {
            for ((p, adam), g) in q_params.iter_mut().zip(opt_q).zip(&critic.grads) {
                adam.update(p, g);
            }
        }
    };
    let mut apply_actor = || {
        if let Some(actor) = actor {
            if cfg.form == SacForm::V1 {
                opt_v.update(v_params, &actor.v_grads);
            }
            if train_policy {
                opt_policy.update(policy_params, &actor.pi_grads);
                if cfg.alpha == Alpha::Auto {
                    opt_alpha.update(std::slice::from_mut(log_alpha), &[actor.alpha_grad]);
                }
            }
        }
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
}

fn input<'a>(dense: &'a [f32], rows: usize, skills: &'a [u16]) -> Input<'a> {
    Input { dense: MatRef::from_column_major_slice(dense, rows, skills.len()), skills }
}

impl CriticWork {
    /// Q gradients into `self.grads`; returns (L_Q summed over Q nets, mean Q of the first).
    fn grads(&mut self, cfg: &SacConfig, nets: &SacNets, batch: &Batch, rewards: &[f32], alpha: f32) -> (f32, f32) {
        let n = batch.len();
        let (o, a) = (batch.obs_dim, batch.act_dim);
        let next_in = input(&batch.next_obs, o, &batch.skills);
        self.targets.clear();
        match cfg.form {
            SacForm::V1 => {
                nets.v.forward(&nets.v_target_params, next_in, &mut self.v_target);
                for ((r, d), v) in rewards.iter().zip(&batch.dones).zip(self.v_target.output()) {
                    self.targets.push(cfg.reward_scale * r + cfg.gamma * (1.0 - d) * v);
                }
            }
            SacForm::V2 => {
                self.next_soft_values(nets, batch, alpha);
                for ((r, d), v) in rewards.iter().zip(&batch.dones).zip(&self.next_values) {
                    self.targets.push(cfg.reward_scale * r + cfg.gamma * (1.0 - d) * v);
                }
            }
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

    /// v2: the soft values min_i Q_target_i(s', a') − α log π(a'|s'), a' ~ π(·|s'), into `next_values`.
    fn next_soft_values(&mut self, nets: &SacNets, batch: &Batch, alpha: f32) {
        let (n, o, a) = (batch.len(), batch.obs_dim, batch.act_dim);
        let gmm = nets.policy.gmm;
        let out_dim = gmm.out_dim();
        nets.policy.net.forward(&nets.policy_params, input(&batch.next_obs, o, &batch.skills), &mut self.pi_next);
        self.next_values.clear();
        self.next_obs_act.clear();
        let (mut x, mut act) = ([0f32; 32], [0f32; 32]);
        let (x, act) = (&mut x[..a], &mut act[..a]);
        for b in 0..n {
            let out = &self.pi_next.output()[b * out_dim..][..out_dim];
            gmm.sample(out, &mut self.rng, x);
            let corr = squash(x, act);
            self.next_values.push(gmm.log_prob(out, x, None, None) - corr);
            self.next_obs_act.extend_from_slice(&batch.next_obs[b * o..][..o]);
            self.next_obs_act.extend_from_slice(act);
        }
        let next_in = input(&self.next_obs_act, o + a, &batch.skills);
        for (params, cache) in nets.q_target_params.iter().zip(&mut self.q_next) {
            nets.q.forward(params, next_in, cache);
        }
        for b in 0..n {
            let q_min = self.q_next.iter().map(|c| c.output()[b]).fold(f32::INFINITY, f32::min);
            self.next_values[b] = q_min - alpha * self.next_values[b];
        }
    }
}

impl ActorWork {
    /// Policy and V gradients into `pi_grads` and `v_grads`.
    fn grads(&mut self, cfg: &SacConfig, nets: &SacNets, batch: &Batch, alpha: f32) -> SacLosses {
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
        let v1 = cfg.form == SacForm::V1;
        let mut losses = SacLosses::default();
        if v1 {
            nets.v.forward(&nets.v_params, obs_in, &mut self.v);
            self.d_v.clear();
            for b in 0..n {
                let err = self.v.output()[b] - (self.q_min[b] - alpha * self.log_pi[b]);
                losses.v_loss += 0.5 * err * err / n as f32;
                self.d_v.push(err / n as f32);
            }
        }
        if cfg.alpha == Alpha::Auto {
            let target = cfg.target_entropy.unwrap_or(-(a as f32));
            let mean_gap = self.log_pi.iter().map(|l| l + target).sum::<f32>() / n as f32;
            self.alpha_grad = -alpha * mean_gap;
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
            PolicyLoss::Reparameterized => self.reparameterized_grads(nets, batch, alpha, &mut losses),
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
        losses.entropy = -self.log_pi.iter().sum::<f32>() / n as f32;
        if v1 {
            nets.v.backward(&nets.v_params, obs_in, &mut self.v, &self.d_v, &mut self.v_grads, None);
            losses.v_mean = self.v.output().iter().sum::<f32>() / n as f32;
        }
        losses
    }

    /// d/d(policy output) of mean(α log π(ã) − min_i Q_i(s, ã)), ã = tanh(μ_c + σ_c ε).
    fn reparameterized_grads(&mut self, nets: &SacNets, batch: &Batch, alpha: f32, losses: &mut SacLosses) {
        let n = batch.len();
        let (o, a) = (batch.obs_dim, batch.act_dim);
        let gmm = nets.policy.gmm;
        let out_dim = gmm.out_dim();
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
            // x = μ_c + e^{log σ_c}·ε: dx/dμ_c = 1, dx/d log σ_c = x − μ_c (times the head's slope).
            let c = self.comps[b];
            for j in 0..a {
                let mu = out[c * s + 1 + j];
                let slope = gmm.log_std.of(out[c * s + 1 + a + j]).1;
                d[c * s + 1 + j] += dx[j];
                d[c * s + 1 + a + j] += dx[j] * (x[j] - mu) * slope;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::ReplayBuffer;
    use common::ipc::wire::Transition;
    use common::nets::gradcheck::check_grads;
    use rand::RngExt;

    const O: usize = 3;
    const A: usize = 2;
    const SKILLS: usize = 2;
    const N: usize = 5;

    fn small(policy_loss: PolicyLoss, q_nets: usize) -> SacConfig {
        SacConfig {
            hidden: vec![6, 5],
            components: 2,
            q_nets,
            batch_size: N,
            alpha: Alpha::Fixed(0.3),
            reg: 0.1,
            policy_loss,
            ..SacConfig::default()
        }
    }

    fn setup(policy_loss: PolicyLoss, q_nets: usize) -> (Sac, Batch, Vec<f32>) {
        setup_with(small(policy_loss, q_nets))
    }

    fn setup_with(cfg: SacConfig) -> (Sac, Batch, Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let nets = SacNets::new(&cfg, O, A, SKILLS, &mut rng);
        let opt = SacOptimizers::new(&nets, &SacConfig { lr: 0.0, ..cfg.clone() });
        let mut sac = Sac::new(&cfg, nets, opt, 12);
        // Distinct targets so the critic tests see a real bootstrap term.
        for p in sac.nets.v_target_params.iter_mut().chain(sac.nets.q_target_params.iter_mut().flatten()) {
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

    /// `sac.reward_scale` is CLAD's `scale_reward`: the Q target of rewards r at scale 3 is the
    /// target of rewards 3r at scale 1, to the bit, in both forms.
    #[test]
    fn reward_scale_multiplies_the_reward_in_the_q_target() {
        for (form, loss) in [(SacForm::V1, PolicyLoss::LikelihoodRatio), (SacForm::V2, PolicyLoss::Reparameterized)] {
            let cfg = SacConfig { form, ..small(loss, 2) };
            let (mut plain, batch, rewards) = setup_with(cfg.clone());
            let (mut scaled, _, _) = setup_with(SacConfig { reward_scale: 3.0, ..cfg });
            let tripled: Vec<f32> = rewards.iter().map(|r| 3.0 * r).collect();
            let a = plain.critic.grads(&plain.cfg, &plain.nets, &batch, &tripled, plain.nets.alpha(&plain.cfg));
            let b = scaled.critic.grads(&scaled.cfg, &scaled.nets, &batch, &rewards, scaled.nets.alpha(&scaled.cfg));
            assert_eq!(a, b, "{form:?}");
            assert_eq!(plain.critic.targets, scaled.critic.targets, "{form:?}");
            assert_eq!(plain.critic.grads, scaled.critic.grads, "{form:?}");
            let (c, _) = plain.critic.grads(&plain.cfg, &plain.nets, &batch, &rewards, plain.nets.alpha(&plain.cfg));
            assert_ne!(a.0, c, "{form:?}: the scale changes the loss");
        }
    }

    #[test]
    fn q_loss_gradient_matches_finite_differences() {
        for q_nets in [1, 2] {
            let (mut sac, batch, rewards) = setup(PolicyLoss::LikelihoodRatio, q_nets);
            let (loss, _) = sac.critic.grads(&sac.cfg, &sac.nets, &batch, &rewards, sac.nets.alpha(&sac.cfg));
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
        let losses = sac.actor.grads(&sac.cfg, &sac.nets, &batch, 0.3);
        let (nets, actor, alpha) = (&sac.nets, &sac.actor, 0.3);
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

    /// Both log σ heads: DIAYN's clipped one and CleanRL's tanh-squashed one.
    #[test]
    fn reparameterized_policy_gradient_matches_finite_differences() {
        for log_std in [common::nets::gmm::LogStd::Clip, common::nets::gmm::LogStd::Tanh] {
            reparameterized_gradient_check(SacConfig { log_std, ..small(PolicyLoss::Reparameterized, 1) });
        }
    }

    fn reparameterized_gradient_check(cfg: SacConfig) {
        let (mut sac, batch, _) = setup_with(cfg);
        let losses = sac.actor.grads(&sac.cfg, &sac.nets, &batch, 0.3);
        let (nets, actor, alpha) = (&sac.nets, &sac.actor, 0.3);
        let gmm = nets.policy.gmm;
        let (s, od) = (2 * A + 1, gmm.out_dim());
        // Recover each sample's noise ε from x = μ_c + σ_c ε.
        let out0 = forward(&nets.policy.net, &nets.policy_params, &batch.obs, O, &batch.skills);
        let eps: Vec<f32> = (0..N * A)
            .map(|i| {
                let (b, j) = (i / A, i % A);
                let c = actor.comps[b];
                let o = &out0[b * od..];
                (actor.x[i] - o[c * s + 1 + j]) / gmm.log_std.of(o[c * s + 1 + A + j]).0.exp()
            })
            .collect();
        let loss = |p: &[f32]| {
            let out = forward(&nets.policy.net, p, &batch.obs, O, &batch.skills);
            let x: Vec<f32> = (0..N * A)
                .map(|i| {
                    let (b, j) = (i / A, i % A);
                    let (c, o) = (actor.comps[b], &out[b * od..]);
                    o[c * s + 1 + j] + gmm.log_std.of(o[c * s + 1 + A + j]).0.exp() * eps[i]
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
            sac.opt = SacOptimizers::new(&sac.nets, &SacConfig { lr: 1e-3, ..sac.cfg.clone() });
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

    fn v2(alpha: Alpha) -> SacConfig {
        SacConfig { form: SacForm::V2, alpha, ..small(PolicyLoss::Reparameterized, 2) }
    }

    #[test]
    fn v2_bootstraps_from_the_target_qs_at_a_sampled_next_action() {
        let (mut sac, batch, rewards) = setup_with(v2(Alpha::Fixed(0.3)));
        assert!(sac.nets.v_params.is_empty() && sac.nets.q_target_params.len() == 2);
        let mut rng = sac.critic.rng.clone();
        let (loss, _) = sac.critic.grads(&sac.cfg, &sac.nets, &batch, &rewards, 0.3);
        // The same a' drawn again, scored on its own.
        let nets = &sac.nets;
        let gmm = nets.policy.gmm;
        let out = forward(&nets.policy.net, &nets.policy_params, &batch.next_obs, O, &batch.skills);
        let y: Vec<f32> = (0..N)
            .map(|b| {
                let (o, mut x, mut act) = (&out[b * gmm.out_dim()..][..gmm.out_dim()], [0f32; A], [0f32; A]);
                gmm.sample(o, &mut rng, &mut x);
                let log_pi = gmm.log_prob(o, &x, None, None) - squash(&x, &mut act);
                let sa: Vec<f32> = batch.next_obs[b * O..][..O].iter().chain(&act).copied().collect();
                let skill = &batch.skills[b..b + 1];
                let q = nets.q_target_params.iter().map(|p| forward(&nets.q, p, &sa, O + A, skill)[0]);
                rewards[b] + 0.99 * (1.0 - batch.dones[b]) * (q.fold(f32::INFINITY, f32::min) - 0.3 * log_pi)
            })
            .collect();
        let q_loss = |p: &[f32]| {
            let q = forward(&nets.q, p, &batch.obs_act, O + A, &batch.skills);
            q.iter().zip(&y).map(|(q, y)| 0.5 * ((q - y) as f64).powi(2) / N as f64).sum::<f64>()
        };
        let total: f64 = nets.q_params.iter().map(|p| q_loss(p)).sum();
        assert!((total - loss as f64).abs() < 1e-5, "{total} vs {loss}");
        for (i, g) in sac.critic.grads.iter().enumerate() {
            check_grads(&format!("q{i}"), g, &mut nets.q_params[i].clone(), &mut |p| q_loss(p));
        }
    }

    #[test]
    fn auto_alpha_steps_log_alpha_against_the_entropy_gap() {
        for (target, direction) in [(-100.0, -1.0), (100.0, 1.0)] {
            let cfg = SacConfig { lr: 0.01, target_entropy: Some(target), ..v2(Alpha::Auto) };
            let (mut sac, batch, rewards) = setup_with(cfg.clone());
            sac.opt = SacOptimizers::new(&sac.nets, &cfg);
            let losses = sac.update(&batch, || &rewards, None);
            assert_eq!(losses.alpha, 1.0);
            // d/d log α of −α·mean(log π + H) at α = 1, and Adam's first step is lr·sign(−grad).
            let gap = -losses.entropy + target;
            assert!((sac.actor.alpha_grad - -gap).abs() < 1e-4 * gap.abs());
            assert!((sac.nets.log_alpha - direction * 0.01).abs() < 1e-6, "{}", sac.nets.log_alpha);
            let log_alpha = sac.nets.log_alpha;
            assert_eq!(sac.update(&batch, || &rewards, None).alpha, log_alpha.exp(), "the next update uses the new α");
        }
    }

    #[test]
    fn delayed_policy_takes_two_steps_every_second_update() {
        let cfg = SacConfig { lr: 1e-3, policy_every: 2, ..v2(Alpha::Fixed(0.3)) };
        let (mut sac, batch, rewards) = setup_with(cfg.clone());
        sac.opt = SacOptimizers::new(&sac.nets, &cfg);
        let before = sac.nets.clone();
        let steps = |s: &Sac| (s.opt.q[0].step, s.opt.policy.step);
        let first = sac.update(&batch, || &rewards, None);
        assert_eq!(steps(&sac), (1, 2));
        let after_turn = sac.nets.clone();
        assert_ne!(after_turn.policy_params, before.policy_params);
        let second = sac.update(&batch, || &rewards, None);
        assert_eq!(steps(&sac), (2, 2));
        assert_eq!(sac.nets.policy_params, after_turn.policy_params, "no policy step between turns");
        assert_ne!(sac.nets.q_params, after_turn.q_params);
        assert_ne!(sac.nets.q_target_params, after_turn.q_target_params, "targets follow every update");
        assert_eq!((second.policy_loss, second.entropy), (first.policy_loss, first.entropy));
        sac.update(&batch, || &rewards, None);
        assert_eq!(steps(&sac), (3, 4));
    }

    #[test]
    fn critic_only_updates_hold_the_policy_and_alpha_and_train_q_and_v() {
        let cfg = SacConfig { lr: 1e-3, alpha: Alpha::Auto, ..small(PolicyLoss::LikelihoodRatio, 1) };
        let (mut sac, batch, rewards) = setup_with(cfg.clone());
        sac.opt = SacOptimizers::new(&sac.nets, &cfg);
        let before = sac.nets.clone();
        sac.update_critics(&batch, || &rewards, None);
        assert_eq!((sac.opt.q[0].step, sac.opt.v.step, sac.opt.policy.step, sac.opt.alpha.step), (1, 1, 0, 0));
        assert_eq!((&sac.nets.policy_params, sac.nets.log_alpha), (&before.policy_params, before.log_alpha));
        assert_ne!(sac.nets.q_params, before.q_params);
        assert_ne!(sac.nets.v_params, before.v_params);
        assert_ne!(sac.nets.v_target_params, before.v_target_params, "the target follows");
        sac.update(&batch, || &rewards, None);
        assert_eq!((sac.opt.policy.step, sac.opt.alpha.step), (1, 1), "an ordinary update steps both again");
        assert_ne!(sac.nets.policy_params, before.policy_params);
    }
}
