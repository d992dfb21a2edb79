//! `launcher discriminate CHECKPOINT --obs V,V,...`: a discriminator's log q(z|s) on one
//! observation, as JSON — a DIAYN run's checkpoint or a distilled student's file; what the Python
//! reader (python/clad_checkpoint.py `Discriminator`) computes, for comparing the two.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};

/// log q(z|s) for every skill z, and the most probable skill.
pub fn discriminate(checkpoint: &Path, obs: &[f64]) -> Result<(Vec<f32>, usize)> {
    let (env, disc) = learner::stored::read_discriminator(checkpoint)?;
    let obs_dim = common::sim::env::obs_dim(&env);
    if obs.len() != obs_dim {
        bail!(
            "{}: its discriminator takes {obs_dim} observation values, --obs has {}",
            checkpoint.display(),
            obs.len()
        );
    }
    let obs: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
    let mut log_q = Vec::new();
    disc.log_probabilities(&obs, &mut Default::default(), &mut log_q);
    // The first of equal maxima, as numpy's argmax.
    let skill = log_q.iter().enumerate().fold(0, |best, (z, &l)| if l > log_q[best] { z } else { best });
    Ok((log_q, skill))
}

#[derive(clap::Args)]
pub struct DiscriminateArgs {
    checkpoint: PathBuf,
    /// The observation, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true, value_parser = crate::args::finite)]
    obs: Vec<f64>,
}

impl DiscriminateArgs {
    pub fn run(self) -> Result<()> {
        let (log_q, skill) = discriminate(&self.checkpoint, &self.obs)?;
        common::out!("{}", serde_json::json!({ "log_q": log_q, "skill": skill }))?;
        Ok(())
    }
}
