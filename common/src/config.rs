//! Experiment configuration: one TOML file per experiment (see `configs/`), every field with the
//! reference value as its default, unknown keys rejected by name, and any field overridable
//! from the command line as `--set section.key=value`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::sim::env::EnvSpec;

use crate::mode::Input;
pub use crate::mode::Mode;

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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub mode: Mode,
    /// Seeds every random stream of the run.
    #[serde(default)]
    pub seed: u64,
    pub env: EnvSpec,
    /// The reward SAC maximises in mode `sac`: "env" (the env's own) or a HERF task name.
    #[serde(default = "default_task")]
    pub task: String,
    #[serde(default)]
    pub sac: SacConfig,
    #[serde(default)]
    pub diayn: DiaynConfig,
    #[serde(default)]
    pub train: TrainConfig,
    #[serde(default)]
    pub retrain: RetrainConfig,
    #[serde(default)]
    pub curriculum: CurriculumConfig,
    #[serde(default)]
    pub distill: DistillConfig,
    #[serde(default)]
    pub finetune: FinetuneConfig,
}

/// Mode `curriculum`: discriminator k shapes the reward from epoch `switch_epochs[k-1]` on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurriculumConfig {
    /// Checkpoints holding a discriminator (a DIAYN run's, or a distill run's `student_w<W>.ckpt`).
    pub discriminators: Vec<std::path::PathBuf>,
    /// Completed epochs after which the next discriminator takes over (one fewer than stages).
    pub switch_epochs: Vec<usize>,
}

/// Distillation targets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Labels {
    /// Cross-entropy on the executed skill (the thesis).
    #[default]
    Hard,
    /// KL(teacher ‖ student) on the teacher's probabilities q(·|s).
    Soft,
}

/// Mode `distill`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistillConfig {
    /// A DIAYN run's checkpoint: its policy generates the data, its discriminator is the teacher.
    pub teacher: Option<std::path::PathBuf>,
    /// One student per width, each `depth` hidden layers of that width.
    pub widths: Vec<usize>,
    pub depth: usize,
    pub labels: Labels,
    /// Samples per skill collected before the first student update (skills taken in turn).
    pub samples_per_skill: usize,
}

impl Default for DistillConfig {
    fn default() -> Self {
        DistillConfig { teacher: None, widths: vec![20, 300], depth: 2, labels: Labels::Hard, samples_per_skill: 1000 }
    }
}

/// One fine-tuned task and the policy skill that serves it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillAssignment {
    pub task: String,
    /// The skill input the task trains (a clone of `source` when `skill != source`).
    pub skill: u32,
    /// The pre-trained skill that scored best on the task.
    pub source: u32,
}

/// Modes `finetune` and `herf`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FinetuneConfig {
    /// A learner checkpoint whose policy is loaded (DIAYN, retrain or curriculum); none = a
    /// randomly initialised policy (the baseline).
    pub policy: Option<std::path::PathBuf>,
    /// Deterministic scoring rollouts per skill when choosing the best skill (2: CLAD-pytorch's
    /// `num_runs` in `configs/mode/finetune.yaml` and `herf.yaml`).
    pub paths_per_skill: usize,
    /// Filled in by the launcher before the run starts (from scoring every skill); a config
    /// that already lists it skips the scoring.
    pub assignment: Vec<SkillAssignment>,
    /// Also load the checkpoint's critics (Q, and V with its target or the Q targets), their
    /// skill columns cloned like the policy's: what the thesis's code does (CLAD-pytorch
    /// `utils/algo_selector.py` loads the whole state dict for DIAYN_finetune and HERF). false =
    /// fresh critics, the thesis text's algorithm and haarnoja/sac's `use_pretrained_values = False`.
    /// Adam states and the replay buffer start fresh either way.
    pub load_critics: bool,
    /// Epochs at the start in which only the critics (Q, V) learn and the policy stays as loaded,
    /// so the policy's first steps follow a critic fitted to the new rewards (beyond the thesis;
    /// 0 = the thesis's algorithm: the policy learns from the first update). Measured in
    /// docs/evidence/finetune_ab/full_budget: it postpones the early fall of HERF, not removes it.
    pub critic_warmup_epochs: usize,
}

impl Default for FinetuneConfig {
    fn default() -> Self {
        FinetuneConfig {
            policy: None,
            paths_per_skill: 2,
            assignment: Vec::new(),
            load_critics: true,
            critic_warmup_epochs: 0,
        }
    }
}

/// Mode `retrain`.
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

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {reason}")]
    Read { path: String, reason: std::io::Error },
    #[error("{path}: not valid TOML: {reason}")]
    Toml { path: String, reason: String },
    #[error("{path}: {key}: {reason}")]
    Field { path: String, key: String, reason: String },
    #[error("--set {0}: expected key=value")]
    SetSyntax(String),
    #[error("--set {arg}: {reason}")]
    SetPath { arg: String, reason: String },
    #[error("--set {first} and --set {second}: the key {key} is given twice")]
    SetTwice { first: String, second: String, key: String },
    #[error("{path}: {reason}")]
    Invalid { path: String, reason: String },
}

impl Config {
    /// Reads a TOML file, applies `--set key=value` overrides and validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let name = path.display().to_string();
        let text = crate::files::read_text(path).map_err(|reason| ConfigError::Read { path: name.clone(), reason })?;
        Self::parse(&text, &name, overrides)
    }

    /// Like `load`, from TOML text; `name` names the source in errors.
    pub fn parse(text: &str, name: &str, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| ConfigError::Toml {
            path: name.to_string(),
            reason: e.message().to_string(),
        })?;
        refuse_a_key_twice(overrides)?;
        for arg in overrides {
            apply_override(&mut table, arg)?;
        }
        let config: Config = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let reason = e.into_inner().message().to_string();
            ConfigError::Field { path: name.to_string(), key, reason }
        })?;
        config.validate().map_err(|reason| ConfigError::Invalid { path: name.to_string(), reason })?;
        Ok(config)
    }

    /// This config changed by `edit` (typed), then by `overrides` (`--set` strings, e.g. a
    /// pipeline's per-stage `set`), and validated again; `name` names the source in errors.
    pub fn edited(
        &self,
        name: &str,
        edit: impl FnOnce(&mut Config),
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let mut config = self.clone();
        edit(&mut config);
        let text = toml::to_string(&config)
            .map_err(|e| ConfigError::Invalid { path: name.to_string(), reason: e.to_string() })?;
        Self::parse(&text, name, overrides)
    }

    fn validate(&self) -> Result<(), String> {
        let s = &self.sac;
        let positive = [
            ("train.epochs", self.train.epochs),
            ("train.eval_episodes", self.train.eval_episodes),
            ("train.eval_max_steps", self.train.eval_max_steps as usize),
            ("sac.batch_size", s.batch_size),
            ("sac.components", s.components),
            ("sac.replay_capacity", s.replay_capacity),
            ("train.steps_per_epoch", self.train.steps_per_epoch),
            ("train.eval_every", self.train.eval_every),
            ("train.threads", self.train.threads),
            ("train.envs_per_actor", self.train.envs_per_actor),
            ("train.weights_every", self.train.weights_every),
            ("train.keep_checkpoints", self.train.keep_checkpoints),
            ("sac.policy_every", s.policy_every),
        ];
        if let Some((key, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(format!("{key} must be at least 1"));
        }
        // Sizes that allocate, bounded before anything is created: a mistyped one would otherwise
        // abort the run on its allocation after its directory (and config) were written.
        let at_most = [
            ("train.eval_episodes", self.train.eval_episodes, 1000),
            ("train.eval_max_steps", self.train.eval_max_steps as usize, 1_000_000),
            ("train.envs_per_actor", self.train.envs_per_actor, 4096),
            ("train.threads", self.train.threads, 1024),
            ("train.keep_checkpoints", self.train.keep_checkpoints, 1000),
            ("train.policy_lag", self.train.policy_lag, MAX_POLICY_LAG),
            ("train.weights_every", self.train.weights_every, MAX_POLICY_LAG),
            ("sac.replay_capacity", s.replay_capacity, MAX_REPLAY),
            ("distill.depth", self.distill.depth, 64),
            ("distill.samples_per_skill", self.distill.samples_per_skill, 1_000_000),
            ("finetune.paths_per_skill", self.finetune.paths_per_skill, 1000),
        ];
        if let Some((key, v, max)) = at_most.iter().find(|(_, v, max)| v > max) {
            return Err(format!("{key} must be at most {max}, not {v}"));
        }
        if s.components > 16 {
            return Err("sac.components must be at most 16".into());
        }
        if !(1..=2).contains(&s.q_nets) {
            return Err(format!("sac.q_nets must be 1 or 2, not {}", s.q_nets));
        }
        if s.hidden.is_empty() || s.hidden.contains(&0) {
            return Err("sac.hidden must list positive widths".into());
        }
        // Checked before anything is allocated: a mistyped width would otherwise abort the run
        // with an allocation failure after creating its directory.
        let widths = [
            ("sac.hidden", &s.hidden),
            ("diayn.disc_hidden", &self.diayn.disc_hidden),
            ("distill.widths", &self.distill.widths),
        ];
        for (key, list) in widths {
            if let Some(w) = list.iter().find(|&&w| w > MAX_WIDTH) {
                return Err(format!(
                    "{key}: width {w} is above {MAX_WIDTH} (one {MAX_WIDTH}-wide layer already holds 16 M weights)"
                ));
            }
        }
        if !(self.train.actor_stall_s.is_finite() && self.train.actor_stall_s > 0.0) {
            return Err(format!(
                "train.actor_stall_s must be a positive number of seconds, not {}",
                self.train.actor_stall_s
            ));
        }
        if s.batch_size > MAX_BATCH {
            return Err(format!("sac.batch_size must be at most {MAX_BATCH}, not {}", s.batch_size));
        }
        if s.min_replay < s.batch_size {
            return Err(format!(
                "sac.min_replay ({}) must be at least sac.batch_size ({})",
                s.min_replay, s.batch_size
            ));
        }
        if s.min_replay > s.replay_capacity {
            return Err("sac.min_replay must not exceed sac.replay_capacity".into());
        }
        for (key, v) in [("sac.gamma", s.gamma), ("sac.tau", s.tau)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{key} must be in [0, 1], not {v}"));
            }
        }
        if s.form == SacForm::V2 && s.policy_loss != PolicyLoss::Reparameterized {
            return Err("sac.form = \"v2\" needs sac.policy_loss = \"reparameterized\" (it has no V baseline)".into());
        }
        if let Some(h) = s.target_entropy.filter(|h| !h.is_finite()) {
            return Err(format!("sac.target_entropy must be a finite number, not {h}"));
        }
        let alpha = match s.alpha {
            Alpha::Fixed(a) => a,
            Alpha::Auto => 0.0,
        };
        for (key, v) in [
            ("sac.lr", s.lr),
            ("sac.policy_lr", s.policy_lr()),
            ("sac.alpha", alpha),
            ("sac.reg", s.reg),
            ("sac.reward_scale", s.reward_scale),
            ("env.reward_scale", self.env.reward_scale as f32),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("{key} must be a finite non-negative number, not {v}"));
            }
        }
        self.mode.rules().validate(self)?;
        if self.mode.uses_skills() {
            if !(2..=MAX_SKILLS).contains(&self.diayn.num_skills) {
                return Err(format!("diayn.num_skills must be in 2..={MAX_SKILLS}, not {}", self.diayn.num_skills));
            }
            if self.diayn.disc_hidden.contains(&0) {
                return Err("diayn.disc_hidden must list positive widths".into());
            }
        }
        if let Some(m) = self.retrain.log_q_min.filter(|m| !m.is_finite() || *m > 0.0) {
            return Err(format!("retrain.log_q_min must be a finite number at most 0 (a log-probability), not {m}"));
        }
        crate::sim::tasks::Task::from_name(&self.task, self.env.kind).map_err(|e| format!("task: {e}"))?;
        Ok(())
    }

    /// The files a run of this config reads from earlier runs (a pipeline's stage inputs), in
    /// the order its mode lists their keys.
    pub fn input_paths(&self) -> Vec<std::path::PathBuf> {
        let mut paths = Vec::new();
        for &input in self.mode.rules().inputs() {
            match input {
                Input::CurriculumDiscriminators => paths.extend(self.curriculum.discriminators.iter().cloned()),
                Input::DistillTeacher => paths.extend(self.distill.teacher.iter().cloned()),
                Input::FinetunePolicy => paths.extend(self.finetune.policy.iter().cloned()),
                Input::RetrainDiscriminator => paths.extend(self.retrain.discriminator.iter().cloned()),
            }
        }
        paths
    }

    /// Replaces the input paths, given as `input_paths` lists them (the same number).
    pub fn set_input_paths(&mut self, paths: &[std::path::PathBuf]) {
        let mut it = paths.iter().cloned();
        for &input in self.mode.rules().inputs() {
            let slots: Vec<&mut std::path::PathBuf> = match input {
                Input::CurriculumDiscriminators => self.curriculum.discriminators.iter_mut().collect(),
                Input::DistillTeacher => self.distill.teacher.iter_mut().collect(),
                Input::FinetunePolicy => self.finetune.policy.iter_mut().collect(),
                Input::RetrainDiscriminator => self.retrain.discriminator.iter_mut().collect(),
            };
            for p in slots {
                *p = it.next().expect("one path per input");
            }
        }
    }

    /// Transitions the whole run takes.
    pub fn total_transitions(&self) -> u64 {
        (self.train.epochs * self.train.steps_per_epoch) as u64
    }

    /// Skills the policy is conditioned on (0 in mode `sac`: no skill input).
    pub fn num_skills(&self) -> usize {
        if self.mode.uses_skills() { self.diayn.num_skills } else { 0 }
    }

    /// The policy network this config's actors and learner share: the env's observation and
    /// action sizes, the skills, `sac.hidden` and `sac.components`.
    pub fn policy_shape(&self) -> crate::nets::policy::PolicyShape {
        let (o, a) = (crate::sim::env::obs_dim(&self.env), crate::sim::env::act_dim(self.env.kind));
        crate::nets::policy::PolicyShape::new(o, self.num_skills(), a, &self.sac.hidden, self.sac.components)
            .with_log_std(self.sac.log_std)
    }

    /// The config as TOML, for the run directory.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

/// `a.b.c=value`: value is parsed as TOML (number, bool, array, quoted string), else taken as a
/// bare string, so `--set env.kind=ant` works.
/// The key an override `KEY=VALUE` sets, as the config names it (spaces around it dropped).
pub fn override_key(arg: &str) -> Option<&str> {
    arg.split_once('=').map(|(k, _)| k.trim())
}

/// Overrides that set one key twice are refused: which one would win is not the user's to guess.
fn refuse_a_key_twice(overrides: &[String]) -> Result<(), ConfigError> {
    for (i, second) in overrides.iter().enumerate() {
        let Some(key) = override_key(second) else { continue };
        if let Some(first) = overrides[..i].iter().find(|a| override_key(a) == Some(key)) {
            return Err(ConfigError::SetTwice { first: first.clone(), second: second.clone(), key: key.to_string() });
        }
    }
    Ok(())
}

fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let (key, raw) = arg.split_once('=').ok_or_else(|| ConfigError::SetSyntax(arg.to_string()))?;
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    let (last, sections) = parts.split_last().expect("split yields one part");
    let mut cur = table;
    for section in sections {
        let entry = cur.entry(section.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
        cur = entry.as_table_mut().ok_or_else(|| ConfigError::SetPath {
            arg: arg.to_string(),
            reason: format!("{section} is not a section"),
        })?;
    }
    cur.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::env::EnvKind;

    const MINIMAL: &str = "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n";

    #[test]
    fn defaults_are_the_reference_values() {
        let c = Config::parse(MINIMAL, "t.toml", &[]).unwrap();
        assert_eq!(c.sac, SacConfig::default());
        assert_eq!((c.sac.gamma, c.sac.tau, c.sac.lr, c.sac.batch_size), (0.99, 0.01, 3e-4, 128));
        assert_eq!((c.sac.alpha, c.sac.components, c.sac.q_nets), (Alpha::Fixed(0.1), 4, 1));
        assert_eq!(c.diayn.num_skills, 50);
        assert_eq!(c.num_skills(), 50);
        assert_eq!(c.train.steps_per_epoch, 1000);
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = Config::parse(&format!("{MINIMAL}[sac]\nlr_q = 1.0\n"), "t.toml", &[]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: sac.lr_q: unknown field `lr_q`"), "{err}");
        let err = Config::parse(MINIMAL, "t.toml", &["train.epoch=3".into()]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: train.epoch: unknown field `epoch`"), "{err}");
    }

    #[test]
    fn overrides_set_nested_values() {
        let sets = ["sac.alpha=0.2", "train.epochs=7", "env.kind=ant", "sac.hidden=[64, 32]", "task=\"env\""]
            .map(String::from);
        let c = Config::parse(MINIMAL, "t.toml", &sets).unwrap();
        assert_eq!(c.sac.alpha, Alpha::Fixed(0.2));
        assert_eq!(c.train.epochs, 7);
        assert_eq!(c.env.kind, EnvKind::Ant);
        assert_eq!(c.sac.hidden, vec![64, 32]);
    }

    #[test]
    fn bad_values_are_errors() {
        let err = Config::parse(MINIMAL, "t.toml", &["sac.q_nets=3".into()]).unwrap_err().to_string();
        assert_eq!(err, "t.toml: sac.q_nets must be 1 or 2, not 3");
        let err = Config::parse(MINIMAL, "t.toml", &["sac.alpha=fast".into()]).unwrap_err().to_string();
        assert!(
            err.starts_with("t.toml: sac.alpha: invalid value: string \"fast\", expected a number or \"auto\""),
            "{err}"
        );
        let err = Config::parse(MINIMAL, "t.toml", &["nonsense".into()]).unwrap_err().to_string();
        assert_eq!(err, "--set nonsense: expected key=value");
        let err = Config::parse("mode = \"diayn\"\n[env]\nkind = \"walker\"\n", "t.toml", &[]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: env.kind: unknown variant `walker`"), "{err}");
        let err = Config::parse("mode = ", "t.toml", &[]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: not valid TOML"), "{err}");
        let err =
            Config::parse(MINIMAL, "t.toml", &["task=run+8".into(), "env.kind=ant".into()]).unwrap_err().to_string();
        assert_eq!(err, "t.toml: task: task run+8 is defined for half_cheetah only, not ant");
        // Values whose structure is valid but that would crash, hang or poison a run.
        let cases = [
            (
                "sac.hidden=[100000,100000]",
                "sac.hidden: width 100000 is above 4096 (one 4096-wide layer already holds 16 M weights)",
            ),
            (
                "diayn.disc_hidden=[300,5000]",
                "diayn.disc_hidden: width 5000 is above 4096 (one 4096-wide layer already holds 16 M weights)",
            ),
            ("train.epochs=0", "train.epochs must be at least 1"),
            ("train.eval_max_steps=0", "train.eval_max_steps must be at least 1"),
            (
                "retrain.log_q_min=nan",
                "retrain.log_q_min must be a finite number at most 0 (a log-probability), not NaN",
            ),
            ("retrain.log_q_min=2.0", "retrain.log_q_min must be a finite number at most 0 (a log-probability), not 2"),
            ("diayn.num_skills=65535", "diayn.num_skills must be in 2..=1024, not 65535"),
            ("sac.batch_size=1000000", "sac.batch_size must be at most 65536, not 1000000"),
            ("train.eval_episodes=100000000", "train.eval_episodes must be at most 1000, not 100000000"),
            ("train.envs_per_actor=1000000", "train.envs_per_actor must be at most 4096, not 1000000"),
            ("sac.replay_capacity=1000000000000", "sac.replay_capacity must be at most 20000000, not 1000000000000"),
            ("train.keep_checkpoints=5000", "train.keep_checkpoints must be at most 1000, not 5000"),
            ("distill.depth=100000", "distill.depth must be at most 64, not 100000"),
        ];
        for (set, want) in cases {
            let err = Config::parse(MINIMAL, "t.toml", &[set.into()]).unwrap_err().to_string();
            assert_eq!(err, format!("t.toml: {want}"), "{set}");
        }
    }

    #[test]
    fn round_trips_through_toml() {
        let c = Config::parse(MINIMAL, "t.toml", &["sac.alpha=0.25".into()]).unwrap();
        assert_eq!(Config::parse(&c.to_toml(), "copy.toml", &[]).unwrap(), c);
        let sets = ["sac.alpha=auto", "sac.form=v2", "sac.policy_loss=reparameterized", "sac.policy_lr=3e-4"];
        let c = Config::parse(MINIMAL, "t.toml", &sets.map(String::from)).unwrap();
        assert_eq!((c.sac.alpha, c.sac.form, c.sac.policy_lr()), (Alpha::Auto, SacForm::V2, 3e-4));
        assert_eq!(Config::parse(&c.to_toml(), "copy.toml", &[]).unwrap(), c);
    }

    #[test]
    fn v2_needs_the_reparameterised_loss() {
        let err = Config::parse(MINIMAL, "t.toml", &["sac.form=v2".into()]).unwrap_err().to_string();
        assert_eq!(err, "t.toml: sac.form = \"v2\" needs sac.policy_loss = \"reparameterized\" (it has no V baseline)");
    }
}
