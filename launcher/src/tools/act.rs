//! `launcher act CHECKPOINT --obs V,V,... [--skill Z]`: the deterministic action of a checkpoint's
//! policy on one observation (the heaviest component's mean, squashed), as JSON — what the Python
//! reader (python/clad_checkpoint.py) computes, for comparing the two.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use rand::SeedableRng;

pub fn act(checkpoint: &Path, obs: &[f64], skill: u16) -> Result<Vec<f32>> {
    let c = common::checkpoint::Checkpoint::read(checkpoint)?;
    let config = learner::stored::header(&c, checkpoint)?.config;
    let shape = config.policy_shape();
    if obs.len() != shape.obs_dim() {
        bail!(
            "{}: its policy takes {} observation values, --obs has {}",
            checkpoint.display(),
            shape.obs_dim(),
            obs.len()
        );
    }
    if config.num_skills() > 0 && skill as usize >= config.num_skills() {
        bail!("{}: skill {skill} is not below its {} skills", checkpoint.display(), config.num_skills());
    }
    let params = learner::stored::policy_of(&c, checkpoint, &config)?;
    let obs: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
    let skills = if config.num_skills() > 0 { vec![skill] } else { Vec::new() };
    let mut action = vec![0.0; shape.act_dim()];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    shape.act(&params, &obs, &skills, true, &mut rng, &mut Default::default(), &mut action);
    Ok(action)
}

/// `launcher act`: the deterministic action of a checkpoint's policy on one observation, as JSON.
#[derive(clap::Args)]
pub struct ActArgs {
    checkpoint: PathBuf,
    /// The observation, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true, value_parser = crate::args::finite)]
    obs: Vec<f64>,
    /// The skill input (policies with skills).
    #[arg(long, default_value_t = 0)]
    skill: u16,
}

impl ActArgs {
    pub fn run(self) -> Result<()> {
        common::out!("{}", serde_json::json!({ "action": act(&self.checkpoint, &self.obs, self.skill)? }))?;
        Ok(())
    }
}
