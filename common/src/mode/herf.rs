//! Mode `herf`: fine-tuning on all 25 HERF tasks at once, one (possibly cloned) skill each.

use super::{FineTuning, Input, ModeRules};
use crate::config::Config;
use crate::sim::tasks::{Task, TaskError};

pub struct Herf;

impl ModeRules for Herf {
    fn fine_tunes(&self) -> Option<FineTuning> {
        Some(FineTuning::HerfTasks)
    }

    fn validate(&self, config: &Config) -> Result<(), String> {
        if config.env.kind != crate::sim::env::EnvKind::HalfCheetah {
            return Err("mode herf: the HERF tasks are defined for half_cheetah only".into());
        }
        super::finetune::validate_fine_tuning(config)
    }

    fn inputs(&self) -> &'static [Input] {
        &[Input::FinetunePolicy]
    }

    /// Each assigned skill on its own task.
    fn skills_and_tasks(&self, config: &Config) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        super::assigned_skills_and_tasks(config, true)
    }
}
