//! Argument types more than one command takes: bounded counts, frame sizes, env names and the
//! env variant flags. Each command's own flags live with its handler, in its module.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use common::sim::env::{EnvKind, EnvSpec, ObsLayout, RewardForm};

/// A count a user types, bounded before anything is created: MIN..=MAX.
pub fn count<const MIN: usize, const MAX: usize>(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (MIN..=MAX).contains(&n) => Ok(n),
        _ => Err(format!("{text:?}: expected a whole number from {MIN} to {MAX}")),
    }
}

/// A number a user types into a network or an env (an observation value): finite and within f32's
/// range, where the nets compute (a NaN would come out of a ReLU as 0, an action that looks fine).
pub fn finite(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (v as f32).is_finite() => Ok(v),
        Ok(v) => Err(format!("{text:?}: {v} is not a finite number within f32's range")),
        Err(_) => Err(format!("{text:?}: expected a number")),
    }
}

/// Refuses a list the user gave with one value twice (`--seeds 0,0` would run one seed and count
/// it as two); `flag` names the list in the refusal.
pub fn distinct<T: PartialEq + std::fmt::Display>(flag: &str, values: &[T]) -> anyhow::Result<()> {
    match values.iter().enumerate().find(|(i, v)| values[..*i].contains(v)) {
        Some((_, v)) => anyhow::bail!("{flag}: {v} is given twice"),
        None => Ok(()),
    }
}

/// Refuses a `--set KEY=VALUE` whose key the command sets itself from one of its flags (`taken`:
/// key and the flag that sets it): the one would silently override the other.
pub fn sets_not_taken(sets: &[String], taken: &[(&str, &str)]) -> anyhow::Result<()> {
    for set in sets {
        let key = common::config::override_key(set);
        if let Some((key, by)) = taken.iter().find(|(k, _)| Some(*k) == key) {
            anyhow::bail!("--set {set}: {key} is set by {by}; give it there, not both");
        }
    }
    Ok(())
}

/// `WIDTHxHEIGHT`, each 16-4096 pixels.
pub fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{text:?}: expected WIDTHxHEIGHT, e.g. 240x180, each 16-4096");
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

pub fn parse_env(name: &str) -> Result<EnvKind, String> {
    EnvKind::from_name(name).map_err(|e| e.to_string())
}

/// Where a command's runs go: this machine, or one `sbatch` job each.
#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum Executor {
    Local,
    Slurm,
}

#[derive(Clone, Copy, ValueEnum)]
/// An env variant's name: Gymnasium's v5 or the thesis's Ant-v1.
pub enum LayoutArg {
    V5,
    #[value(name = "ant_v1")]
    AntV1,
}

/// Departures from the default v5 semantics.
#[derive(Args)]
pub struct VariantArgs {
    /// MJCF file to load instead of the built-in model.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Observation layout (ant_v1 = the thesis's 111-value Ant observation).
    #[arg(long, value_enum, default_value = "v5")]
    obs_layout: LayoutArg,
    /// Multiplies the env's own reward.
    #[arg(long, default_value_t = 1.0)]
    reward_scale: f64,
    /// Reward form (ant_v1 = gym 0.7.4's Ant-v1 reward: subtree centre of mass, survive bonus on every step).
    #[arg(long, value_enum, default_value = "v5")]
    reward_form: LayoutArg,
}

impl VariantArgs {
    pub fn apply(&self, spec: &mut EnvSpec) {
        spec.model_path = self.model.clone();
        spec.obs_layout = match self.obs_layout {
            LayoutArg::V5 => ObsLayout::V5,
            LayoutArg::AntV1 => ObsLayout::AntV1,
        };
        spec.reward_scale = self.reward_scale;
        spec.reward_form = match self.reward_form {
            LayoutArg::V5 => RewardForm::V5,
            LayoutArg::AntV1 => RewardForm::AntV1,
        };
    }
}
