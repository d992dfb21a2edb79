//! Mode `herf`: fine-tuning on all 25 HERF tasks at once, one (possibly cloned) skill each.

use std::path::PathBuf;

use super::{FineTuning, FinetuneConfig, ModeFile, ModeRules, ObjectiveKind, ModeSections};
use crate::config::sections::{Common, RetrainConfig};
use crate::sim::tasks::{Task, TaskError};

/// Mode `herf`: the fine-tuning settings of `[finetune]`, every HERF task at once.
#[derive(Clone, Debug, PartialEq)]
pub struct Herf(pub FinetuneConfig);

impl ModeRules for Herf {
    fn fine_tuning(&self) -> Option<(FineTuning, &FinetuneConfig)> {
        Some((FineTuning::HerfTasks, &self.0))
    }

    fn fine_tuning_mut(&mut self) -> Option<&mut FinetuneConfig> {
        Some(&mut self.0)
    }

    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::FineTune(&self.0)
    }

    fn validate(&self, config: Common<'_>) -> Result<(), String> {
        if config.env.kind != crate::sim::env::EnvKind::HalfCheetah {
            return Err("mode herf: the HERF tasks are defined for half_cheetah only".into());
        }
        self.0.validate_fine_tuning(config)
    }

    fn inputs_mut<'a>(&'a mut self, retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        self.0.inputs_mut(retrain)
    }

    /// Each assigned skill on its own task.
    fn skills_and_tasks(&self, config: Common<'_>) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        self.0.assigned_skills_and_tasks(config, true)
    }
}

impl ModeFile for Herf {
    fn from_sections(sections: &mut ModeSections) -> Self {
        Herf(FinetuneConfig::from_sections(sections))
    }

    fn to_sections(&self, sections: &mut ModeSections) {
        self.0.to_sections(sections)
    }
}
