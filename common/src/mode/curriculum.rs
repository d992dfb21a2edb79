//! Mode `curriculum`: a fresh agent on a schedule of frozen discriminators
//! (`curriculum.discriminators`, switched after `curriculum.switch_epochs`), scored on the
//! original (`retrain.discriminator`).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ModeFile, ModeRules, ObjectiveKind, ModeSections};
use crate::config::sections::{Common, RetrainConfig};

/// Mode `curriculum` (`[curriculum]`): discriminator k shapes the reward from epoch
/// `switch_epochs[k-1]` on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurriculumConfig {
    /// Checkpoints holding a discriminator (a DIAYN run's, or a distill run's `student_w<W>.ckpt`).
    pub discriminators: Vec<PathBuf>,
    /// Completed epochs after which the next discriminator takes over (one fewer than stages).
    pub switch_epochs: Vec<usize>,
}

impl ModeRules for CurriculumConfig {
    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::Frozen
    }

    fn validate(&self, config: Common<'_>) -> Result<(), String> {
        if self.discriminators.is_empty() {
            return Err("mode curriculum needs curriculum.discriminators (one checkpoint per stage)".into());
        }
        if self.switch_epochs.len() + 1 != self.discriminators.len() {
            return Err(format!(
                "curriculum.switch_epochs needs {} entries for {} discriminators, not {}",
                self.discriminators.len() - 1,
                self.discriminators.len(),
                self.switch_epochs.len()
            ));
        }
        if self.switch_epochs.windows(2).any(|w| w[0] >= w[1]) || self.switch_epochs.first() == Some(&0) {
            return Err("curriculum.switch_epochs must be positive and increasing".into());
        }
        if let Some(&e) = self.switch_epochs.last().filter(|&&e| e >= config.train.epochs) {
            return Err(format!("curriculum.switch_epochs: {e} is not below train.epochs ({})", config.train.epochs));
        }
        Ok(())
    }

    fn inputs_mut<'a>(&'a mut self, retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        self.discriminators.iter_mut().chain(retrain.discriminator.iter_mut()).collect()
    }

    fn frozen_schedule(&self, _config: Common<'_>) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        Some((self.discriminators.clone(), self.switch_epochs.clone()))
    }
}

impl ModeFile for CurriculumConfig {
    fn from_sections(sections: &mut ModeSections) -> Self {
        sections.curriculum.take().unwrap_or_default()
    }

    fn to_sections(&self, sections: &mut ModeSections) {
        sections.curriculum = Some(self.clone());
    }
}
