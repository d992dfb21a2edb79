//! `launcher env-replay FILE.json`: the contract other tools check the physics with.
//!
//! Input: `{"env": "half_cheetah"|"ant", "qpos": [...], "qvel": [...], "actions": [[...], ...]}`
//! (other keys ignored). Sets that exact state at time 0, applies the actions in order and prints
//! JSON lines: `{"obs": [...]}` for the state as set, then `{"obs": [...], "reward": r,
//! "terminated": bool}` per action, stopping after a termination.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::sim::env::{Env, EnvKind, EnvSpec};
use serde::Deserialize;

#[derive(Deserialize)]
struct ReplayInput {
    env: String,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    actions: Vec<Vec<f64>>,
}

pub fn run(file: &Path, spec_overrides: impl FnOnce(&mut EnvSpec), out: &mut impl Write) -> Result<()> {
    let name = file.display();
    let text = common::files::read_text(file).with_context(|| format!("{name}: cannot read"))?;
    let input: ReplayInput = serde_json::from_str(&text).map_err(|e| {
        if ["NaN", "Infinity"].iter().any(|t| text.contains(t)) {
            anyhow::anyhow!("{name}: NaN and Infinity are not numbers in JSON; every value must be finite")
        } else {
            anyhow::anyhow!("{name}: not a valid env-replay JSON: {e}")
        }
    })?;
    let mut spec = EnvSpec::new(EnvKind::from_name(&input.env).with_context(|| format!("{name}"))?);
    spec_overrides(&mut spec);
    let mut env = Env::new(&spec)?;
    for (i, action) in input.actions.iter().enumerate() {
        if action.len() != env.act_dim() {
            bail!("{name}: action {i} has {} values, {} takes {}", action.len(), input.env, env.act_dim());
        }
        if let Some(v) = action.iter().find(|v| !v.is_finite()) {
            bail!("{name}: action {i} holds {v}, not a finite number");
        }
    }
    env.set_state(&input.qpos, &input.qvel).with_context(|| format!("{name}"))?;

    // Every line is held until the last step succeeded: input that makes the simulation unstable
    // gets its one error line and no partial output.
    let mut lines = Vec::with_capacity(input.actions.len() + 1);
    let mut obs = vec![0.0; env.obs_dim()];
    env.observe(&mut obs);
    lines.push(serde_json::json!({ "obs": obs }).to_string());
    for action in &input.actions {
        let step = env.step(action, &mut obs).with_context(|| format!("{name}"))?;
        lines.push(serde_json::json!({ "obs": obs, "reward": step.reward, "terminated": step.terminated }).to_string());
        if step.terminated {
            break;
        }
    }
    let write = || -> std::io::Result<()> {
        for line in lines {
            writeln!(out, "{line}")?;
        }
        out.flush()
    };
    // `out` is stdout but in tests.
    write().context("cannot write to stdout")
}

/// `launcher env-replay`: replay actions from an exact state, one JSON line per step.
#[derive(clap::Args)]
pub struct EnvReplayArgs {
    file: PathBuf,
    #[command(flatten)]
    variant: crate::args::VariantArgs,
}

impl EnvReplayArgs {
    pub fn run(self) -> Result<()> {
        run(&self.file, |spec| self.variant.apply(spec), &mut std::io::stdout().lock())
    }
}
