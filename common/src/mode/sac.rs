//! Mode `sac`: SAC on the task reward, no skills.

use super::{ModeFile, ModeRules, ObjectiveKind};
use crate::config::{Config, ConfigFile};
use crate::sim::tasks::{Task, TaskError};

/// Mode `sac` has no settings of its own.
#[derive(Clone, Debug, PartialEq)]
pub struct Sac;

impl ModeRules for Sac {
    fn uses_skills(&self) -> bool {
        false
    }

    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::TaskReward
    }

    /// Skill 0 (the policy takes no skill) on the config's task.
    fn skills_and_tasks(&self, config: &Config) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        Ok((vec![0], vec![Task::from_name(&config.task, config.env.kind)?]))
    }
}

impl ModeFile for Sac {
    fn from_file(_: &mut ConfigFile) -> Self {
        Sac
    }

    fn to_file(&self, _: &mut ConfigFile) {}
}
