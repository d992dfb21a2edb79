//! Experiment configuration: one TOML file per experiment (see `configs/`), every field with the
//! reference value as its default, unknown keys rejected by name, and any field overridable
//! from the command line as `--set section.key=value`. This file is what a config holds: a run's
//! `Config` (its mode with that mode's settings, and the sections every mode reads: `sections`)
//! and the `ConfigFile` it is read from and written as; `load` reads, overrides and validates it
//! (each mode's own checks are in `crate::mode`).

use serde::{Deserialize, Serialize};

use crate::mode::ModeSections;
pub use crate::mode::{CurriculumConfig, DistillConfig, FinetuneConfig, Labels, Mode, ModeName, SkillAssignment};
use crate::sim::env::EnvSpec;

pub mod sections;
pub use sections::*;

/// A run's config: the mode with its own settings, and the sections every mode reads. It is
/// read and written as a `ConfigFile`, which holds the other modes' sections too.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "ConfigFile", into = "ConfigFile")]
pub struct Config {
    pub mode: Mode,
    /// Seeds every random stream of the run.
    pub seed: u64,
    pub env: EnvSpec,
    /// The reward SAC maximises in mode `sac`: "env" (the env's own) or a HERF task name.
    pub task: String,
    pub sac: SacConfig,
    pub diayn: DiaynConfig,
    pub train: TrainConfig,
    pub retrain: RetrainConfig,
}

/// A config file's shape: `mode = "…"` and every section. A pipeline's base config is one (it
/// names the settings of its later stages' modes too); a run's `Config` is read from one and
/// written as one with its own mode's section only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    pub mode: ModeName,
    #[serde(default)]
    pub seed: u64,
    pub env: EnvSpec,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curriculum: Option<CurriculumConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distill: Option<DistillConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finetune: Option<FinetuneConfig>,
}

impl From<ConfigFile> for Config {
    fn from(file: ConfigFile) -> Config {
        let ConfigFile { mode, seed, env, task, sac, diayn, train, retrain, curriculum, distill, finetune } = file;
        let mode = Mode::from_sections(mode, &mut ModeSections { curriculum, distill, finetune });
        Config { mode, seed, env, task, sac, diayn, train, retrain }
    }
}

impl From<Config> for ConfigFile {
    fn from(c: Config) -> ConfigFile {
        let Config { mode, seed, env, task, sac, diayn, train, retrain } = c;
        let mut sections = ModeSections::default();
        mode.to_sections(&mut sections);
        let ModeSections { curriculum, distill, finetune } = sections;
        ConfigFile { mode: mode.tag(), seed, env, task, sac, diayn, train, retrain, curriculum, distill, finetune }
    }
}

impl Config {
    /// The keys every mode reads, for the mode's rules.
    pub fn common(&self) -> Common<'_> {
        let (env, task, diayn, train, retrain) =
            (&self.env, self.task.as_str(), &self.diayn, &self.train, &self.retrain);
        Common { env, task, diayn, train, retrain }
    }
}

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

mod load;

pub use load::override_key;
