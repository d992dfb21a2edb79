//! The sections of a config every mode reads (`[sac]`, `[diayn]`, `[train]`, `[retrain]`), their
//! defaults (the reference values) and bounds; `Common` is how a mode's rules see them.

use serde::{Deserialize, Serialize};

use crate::sim::env::EnvSpec;

/// The keys every mode reads, as a mode's rules see them (`Config::common`).
#[derive(Clone, Copy, Debug)]
pub struct Common<'a> {
    pub env: &'a EnvSpec,
    pub task: &'a str,
    pub diayn: &'a DiaynConfig,
    pub train: &'a TrainConfig,
    pub retrain: &'a RetrainConfig,
}

/// How the policy gradient is formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyLoss {
    /// The reference's form (DIAYN / SAC v1 with a GMM): mean(log π · sg(α log π − Q + V)) + reg;
    /// the gradient flows through log π only.
    LikelihoodRatio,
    /// mean(α log π(a) − Q(s, a)) + reg with a = tanh(μ_c + σ_c ε): the gradient also flows
    /// through the sampled action into Q (component c held fixed).
    Reparameterized,
}

/// The original discriminator (`discriminator`: what mode `retrain` trains on, and what every
/// mode but `diayn` is scored on) and the clamp of every pseudo-reward scored on a discriminator.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RetrainConfig {
    /// A learner checkpoint of a DIAYN run; its discriminator is loaded and frozen.
    pub discriminator: Option<std::path::PathBuf>,
    /// Lower clamp of log q(z|s) in the pseudo-reward (the thesis's code: −8).
    pub log_q_min: Option<f32>,
}

impl RetrainConfig {
    pub fn log_q_min(&self) -> f32 {
        self.log_q_min.unwrap_or(-8.0)
    }
}

/// `task`'s default: the env's own reward (the pipeline's `[pipeline] task` defaults to it too).
pub fn default_task() -> String {
    "env".into()
}

/// Which SAC: the thesis's v1 (a V network bootstraps Q) or v2 (twin target Q's, no V).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SacForm {
    /// Haarnoja et al. 2018a, as DIAYN's code runs it: y = r + γ(1 − d)·V̄(s'),
    /// V(s) ← min Q(s, a) − α log π(a|s), a Polyak target V.
    V1,
    /// Haarnoja et al. 2018b (CleanRL's form): y = r + γ(1 − d)·(min_i Q̄_i(s', a') − α log π(a'|s')),
    /// a' ~ π(·|s'), a Polyak target per Q; no V network. Needs the reparameterised policy loss.
    V2,
}

/// The entropy scale α: a fixed number, or `"auto"` — log α learned by Adam (rate `sac.lr`) so the
/// policy's entropy tracks `sac.target_entropy` (Haarnoja et al. 2018b), starting at α = 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Alpha {
    Fixed(f32),
    Auto,
}

impl Serialize for Alpha {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Alpha::Fixed(a) => s.serialize_f32(*a),
            Alpha::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Alpha {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = Alpha;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Alpha, E> {
                Ok(Alpha::Fixed(v as f32))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Alpha, E> {
                Ok(Alpha::Fixed(v as f32))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Alpha, E> {
                Ok(Alpha::Fixed(v as f32))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Alpha, E> {
                match v {
                    "auto" => Ok(Alpha::Auto),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(Visit)
    }
}

/// SAC; the defaults are v1 as DIAYN used it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    pub form: SacForm,
    /// Discount γ.
    pub gamma: f32,
    /// Polyak rate of the target V network.
    pub tau: f32,
    /// Adam learning rate of the critics (Q, V) and of log α.
    pub lr: f32,
    /// Adam learning rate of the policy (none: `lr`).
    pub policy_lr: Option<f32>,
    pub batch_size: usize,
    /// Entropy scale α (0.1 for DIAYN, 1.0 for fine-tuning and retraining), or "auto".
    pub alpha: Alpha,
    /// Multiplies the reward in the Q target, whatever the mode's reward is (the env's, a task's,
    /// DIAYN's or a frozen discriminator's pseudo-reward): CLAD-pytorch's `scale_reward`
    /// (`ys = self._scale_reward * reward + …` in algos/sac.py, diayn.py, diayn_retrain.py), 3 for
    /// ant. Returns are logged unscaled. An effective entropy weight of α / reward_scale.
    pub reward_scale: f32,
    /// The entropy `alpha = "auto"` aims at (none: −|A|, the action dimension).
    pub target_entropy: Option<f32>,
    /// Policy (and V, α) steps only every k-th update, k of them at once (TD3's delay as CleanRL
    /// runs it: the same number of policy steps, on fresher critics).
    pub policy_every: usize,
    /// Hidden widths of the policy, Q and V networks.
    pub hidden: Vec<usize>,
    /// Mixture components K of the GMM policy.
    pub components: usize,
    /// How the policy's log σ is read from its output: "clip" (DIAYN's reference) or "tanh"
    /// (CleanRL's; starts with σ ≈ 0.22 instead of 1).
    pub log_std: crate::nets::gmm::LogStd,
    /// How the policy, Q and V networks start: "xavier" (DIAYN's reference) or "torch"
    /// (PyTorch's `nn.Linear` default, as CleanRL's networks start).
    pub init: crate::nets::nn::Init,
    /// Weight of the policy regulariser ½(mean log σ² + mean μ²).
    pub reg: f32,
    /// 1 = one Q network (the reference); 2 = twin Q with the minimum.
    pub q_nets: usize,
    pub policy_loss: PolicyLoss,
    pub replay_capacity: usize,
    /// No gradient steps before the replay buffer holds this many transitions.
    pub min_replay: usize,
    /// Each actor loop's first `random_steps` actions are uniform in [−1, 1]^A instead of the
    /// policy's (a restarted actor process does not repeat them).
    pub random_steps: usize,
}

impl SacConfig {
    pub fn policy_lr(&self) -> f32 {
        self.policy_lr.unwrap_or(self.lr)
    }
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            form: SacForm::V1,
            gamma: 0.99,
            tau: 0.01,
            lr: 3e-4,
            policy_lr: None,
            batch_size: 128,
            alpha: Alpha::Fixed(0.1),
            reward_scale: 1.0,
            target_entropy: None,
            policy_every: 1,
            hidden: vec![300, 300],
            components: 4,
            log_std: crate::nets::gmm::LogStd::Clip,
            init: crate::nets::nn::Init::Xavier,
            reg: 1e-3,
            q_nets: 1,
            policy_loss: PolicyLoss::LikelihoodRatio,
            replay_capacity: 1_000_000,
            min_replay: 1000,
            random_steps: 0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiaynConfig {
    pub num_skills: usize,
    /// Hidden widths of the discriminator q(z|s).
    pub disc_hidden: Vec<usize>,
}

impl Default for DiaynConfig {
    fn default() -> Self {
        DiaynConfig { num_skills: 50, disc_hidden: vec![300, 300] }
    }
}

/// How a GMM policy acts deterministically.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalAction {
    /// The component mean the agent's Q values most (CLAD-pytorch `policies/gmm_policy.py`,
    /// haarnoja/sac `sac/policies/gmm.py`); the heaviest component where there is no Q.
    ArgmaxQ,
    /// The heaviest component's mean (this project before 2026-12-14), for A/B runs.
    Heaviest,
    /// A sample of the policy, as in training (not deterministic: seeded by the validation's
    /// seed) — not how the thesis validates; for asking how far the deterministic action's
    /// rollouts are from the states training visits.
    Sample,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub epochs: usize,
    /// Env steps per epoch; one gradient step per env step once the buffer is warm.
    pub steps_per_epoch: usize,
    /// Validate every this many epochs (and after the last).
    pub eval_every: usize,
    /// Deterministic validation episodes per skill (per run in mode `sac`).
    pub eval_episodes: usize,
    /// Cut validation episodes at this many steps (1000 = the env's time limit).
    pub eval_max_steps: u32,
    /// The deterministic action of validation, skill scoring and profiles.
    pub eval_action: EvalAction,
    /// Write a checkpoint every this many epochs (and after the last); 0 = only at the end.
    pub checkpoint_every: usize,
    /// Checkpoints kept: the newest as `checkpoint.ckpt`, the ones before it as
    /// `checkpoint.1.ckpt`, ...; a resume falls back to an older one if the newest is damaged.
    pub keep_checkpoints: usize,
    /// Threads for the learner update (1 or 2 are useful on this machine).
    pub threads: usize,
    /// Environments stepped together by the actor loop (batched inference).
    pub envs_per_actor: usize,
    /// Write every accepted transition to `transitions.mcap` in the run directory.
    pub log_mcap: bool,
    /// Distributed mode: the fixed policy lag, in transitions. An actor's batch whose first
    /// transition is the run's t-th is acted with the learner's weights after t − policy_lag
    /// transitions (rounded down to a multiple of `weights_every`; the initial weights while that
    /// is negative), waiting for them if need be: a run is determined by its config and seed.
    /// 0 (with `weights_every = 1`) is lockstep: the single-process run's weights, bit for bit.
    pub policy_lag: usize,
    /// Distributed mode: the versions actors act with are the learner's weights after a multiple
    /// of this many transitions (1: every version; larger: fewer broadcasts, a lag up to
    /// `policy_lag + weights_every − 1`).
    pub weights_every: usize,
    /// Distributed mode: an actor whose transitions stop arriving for this many seconds while it
    /// uses no CPU (stopped, hung), or for 5 × as long while it does, is killed and restarted like
    /// one that died.
    pub actor_stall_s: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 1000,
            steps_per_epoch: 1000,
            eval_every: 1,
            eval_episodes: 1,
            eval_max_steps: 1000,
            eval_action: EvalAction::ArgmaxQ,
            checkpoint_every: 10,
            keep_checkpoints: 3,
            threads: 1,
            envs_per_actor: 1,
            log_mcap: true,
            policy_lag: DEFAULT_POLICY_LAG,
            weights_every: 1,
            actor_stall_s: 60.0,
        }
    }
}

/// `train.policy_lag`'s default: the smallest lag that keeps one actor of one env off the
/// learner's critical path on a 2-core machine (BENCHMARKS.md, "policy lag").
pub const DEFAULT_POLICY_LAG: usize = 1;
/// The largest `train.policy_lag` (and `train.weights_every`): the versions in flight are kept in
/// shared memory.
pub const MAX_POLICY_LAG: usize = 10_000;

/// The widest layer a config may ask for.
pub const MAX_WIDTH: usize = 4096;
/// The most skills a config may ask for (the thesis: 50; each is a one-hot input of every net).
pub const MAX_SKILLS: usize = 1024;
/// The largest minibatch.
pub const MAX_BATCH: usize = 65536;
/// The largest replay buffer (the thesis: 1 M; 20 M Ant transitions are ~18 GB).
pub const MAX_REPLAY: usize = 20_000_000;
