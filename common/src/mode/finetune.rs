//! Mode `finetune`: a pre-trained (or random) policy fine-tuned on the config's `task`, on the
//! skill that scores best on it.

use super::{FineTuning, Input, ModeRules};
use crate::config::Config;
use crate::sim::tasks::{Task, TaskError};

pub struct Finetune;

impl ModeRules for Finetune {
    fn fine_tunes(&self) -> Option<FineTuning> {
        Some(FineTuning::OneTask)
    }

    fn validate(&self, config: &Config) -> Result<(), String> {
        validate_fine_tuning(config)
    }

    fn inputs(&self) -> &'static [Input] {
        &[Input::FinetunePolicy]
    }

    fn skills_and_tasks(&self, config: &Config) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        super::assigned_skills_and_tasks(config, false)
    }
}

/// The checks both fine-tuning modes make: scoring rollouts, and an assignment (if given) of
/// existing skills to known tasks.
pub(super) fn validate_fine_tuning(config: &Config) -> Result<(), String> {
    if config.finetune.paths_per_skill == 0 {
        return Err("finetune.paths_per_skill must be at least 1".into());
    }
    for a in &config.finetune.assignment {
        if a.skill as usize >= config.diayn.num_skills || a.source as usize >= config.diayn.num_skills {
            return Err(format!("finetune.assignment: skill {} is not below diayn.num_skills", a.skill));
        }
        Task::from_name(&a.task, config.env.kind).map_err(|e| format!("finetune: {e}"))?;
    }
    Ok(())
}
