//! Mode `finetune`: a pre-trained (or random) policy fine-tuned on the config's `task`, on the
//! skill that scores best on it.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{FineTuning, ModeFile, ModeRules, ObjectiveKind, ModeSections};
use crate::config::sections::{Common, RetrainConfig};
use crate::sim::tasks::{Task, TaskError};

/// One fine-tuned task and the policy skill that serves it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillAssignment {
    pub task: String,
    /// The skill input the task trains (a clone of `source` when `skill != source`).
    pub skill: u32,
    /// The pre-trained skill that scored best on the task.
    pub source: u32,
}

/// Modes `finetune` and `herf` (`[finetune]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FinetuneConfig {
    /// A learner checkpoint whose policy is loaded (DIAYN, retrain or curriculum); none = a
    /// randomly initialised policy (the baseline).
    pub policy: Option<PathBuf>,
    /// Deterministic scoring rollouts per skill when choosing the best skill (2: CLAD-pytorch's
    /// `num_runs` in `configs/mode/finetune.yaml` and `herf.yaml`).
    pub paths_per_skill: usize,
    /// Filled in by the launcher before the run starts (from scoring every skill); a config
    /// that already lists it skips the scoring.
    pub assignment: Vec<SkillAssignment>,
    /// Also load the checkpoint's critics (Q, and V with its target or the Q targets), their
    /// skill columns cloned like the policy's: what the thesis's code does (CLAD-pytorch
    /// `utils/algo_selector.py` loads the whole state dict for DIAYN_finetune and HERF). false =
    /// fresh critics, the thesis text's algorithm and haarnoja/sac's `use_pretrained_values = False`.
    /// Adam states and the replay buffer start fresh either way.
    pub load_critics: bool,
    /// Epochs at the start in which only the critics (Q, V) learn and the policy stays as loaded,
    /// so the policy's first steps follow a critic fitted to the new rewards (beyond the thesis;
    /// 0 = the thesis's algorithm: the policy learns from the first update). Measured in
    /// docs/evidence/finetune_ab/full_budget: it postpones the early fall of HERF, not removes it.
    pub critic_warmup_epochs: usize,
}

impl Default for FinetuneConfig {
    fn default() -> Self {
        FinetuneConfig {
            policy: None,
            paths_per_skill: 2,
            assignment: Vec::new(),
            load_critics: true,
            critic_warmup_epochs: 0,
        }
    }
}

impl ModeRules for FinetuneConfig {
    fn fine_tuning(&self) -> Option<(FineTuning, &FinetuneConfig)> {
        Some((FineTuning::OneTask, self))
    }

    fn fine_tuning_mut(&mut self) -> Option<&mut FinetuneConfig> {
        Some(self)
    }

    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::FineTune(self)
    }

    fn validate(&self, config: Common<'_>) -> Result<(), String> {
        self.validate_fine_tuning(config)
    }

    fn inputs_mut<'a>(&'a mut self, _retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        self.policy.iter_mut().collect()
    }

    fn skills_and_tasks(&self, config: Common<'_>) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        self.assigned_skills_and_tasks(config, false)
    }
}

impl ModeFile for FinetuneConfig {
    fn from_sections(sections: &mut ModeSections) -> Self {
        sections.finetune.take().unwrap_or_default()
    }

    fn to_sections(&self, sections: &mut ModeSections) {
        sections.finetune = Some(self.clone());
    }
}

impl FinetuneConfig {
    /// The checks both fine-tuning modes make: scoring rollouts, and an assignment (if given) of
    /// existing skills to known tasks.
    pub(super) fn validate_fine_tuning(&self, config: Common<'_>) -> Result<(), String> {
        if self.paths_per_skill == 0 {
            return Err("finetune.paths_per_skill must be at least 1".into());
        }
        for a in &self.assignment {
            if a.skill as usize >= config.diayn.num_skills || a.source as usize >= config.diayn.num_skills {
                return Err(format!("finetune.assignment: skill {} is not below diayn.num_skills", a.skill));
            }
            Task::from_name(&a.task, config.env.kind).map_err(|e| format!("finetune: {e}"))?;
        }
        Ok(())
    }

    /// The assigned skills and the task each trains: its own (HERF) or the config's `task`.
    pub(super) fn assigned_skills_and_tasks(
        &self,
        config: Common<'_>,
        own_tasks: bool,
    ) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        let task = |name: &str| Task::from_name(if own_tasks { name } else { config.task }, config.env.kind);
        let tasks = self.assignment.iter().map(|a| task(&a.task)).collect::<Result<_, _>>()?;
        Ok((self.assignment.iter().map(|a| a.skill).collect(), tasks))
    }
}
