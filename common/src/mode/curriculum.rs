//! Mode `curriculum`: a fresh agent on a schedule of frozen discriminators
//! (`curriculum.discriminators`, switched after `curriculum.switch_epochs`), scored on the
//! original (`retrain.discriminator`).

use std::path::PathBuf;

use super::{Input, ModeRules};
use crate::config::Config;

pub struct Curriculum;

impl ModeRules for Curriculum {
    fn validate(&self, config: &Config) -> Result<(), String> {
        let c = &config.curriculum;
        if c.discriminators.is_empty() {
            return Err("mode curriculum needs curriculum.discriminators (one checkpoint per stage)".into());
        }
        if c.switch_epochs.len() + 1 != c.discriminators.len() {
            return Err(format!(
                "curriculum.switch_epochs needs {} entries for {} discriminators, not {}",
                c.discriminators.len() - 1,
                c.discriminators.len(),
                c.switch_epochs.len()
            ));
        }
        if c.switch_epochs.windows(2).any(|w| w[0] >= w[1]) || c.switch_epochs.first() == Some(&0) {
            return Err("curriculum.switch_epochs must be positive and increasing".into());
        }
        if let Some(&e) = c.switch_epochs.last().filter(|&&e| e >= config.train.epochs) {
            return Err(format!("curriculum.switch_epochs: {e} is not below train.epochs ({})", config.train.epochs));
        }
        Ok(())
    }

    fn inputs(&self) -> &'static [Input] {
        &[Input::CurriculumDiscriminators, Input::RetrainDiscriminator]
    }

    fn frozen_schedule(&self, config: &Config) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        Some((config.curriculum.discriminators.clone(), config.curriculum.switch_epochs.clone()))
    }
}
