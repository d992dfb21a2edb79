//! Mode `sac`: SAC on the task reward, no skills.

use super::ModeRules;
use crate::config::Config;
use crate::sim::tasks::{Task, TaskError};

pub struct Sac;

impl ModeRules for Sac {
    fn uses_skills(&self) -> bool {
        false
    }

    fn validate(&self, _config: &Config) -> Result<(), String> {
        Ok(())
    }

    /// Skill 0 (the policy takes no skill) on the config's task.
    fn skills_and_tasks(&self, config: &Config) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        Ok((vec![0], vec![Task::from_name(&config.task, config.env.kind)?]))
    }
}
