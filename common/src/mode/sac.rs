//! Mode `sac`: SAC on the task reward, no skills.

use super::{ModeFile, ModeRules, ObjectiveKind, ModeSections};
use crate::config::sections::Common;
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
    fn skills_and_tasks(&self, config: Common<'_>) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        Ok((vec![0], vec![Task::from_name(config.task, config.env.kind)?]))
    }
}

impl ModeFile for Sac {
    fn from_sections(_: &mut ModeSections) -> Self {
        Sac
    }

    fn to_sections(&self, _: &mut ModeSections) {}
}
