//! Mode `distill`: student discriminators learn the skills of a frozen DIAYN run
//! (`distill.teacher`); no SAC update.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ModeFile, ModeRules, ObjectiveKind, ModeSections};
use crate::config::sections::{Common, RetrainConfig};

/// Distillation targets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Labels {
    /// Cross-entropy on the executed skill (the thesis).
    #[default]
    Hard,
    /// KL(teacher ‖ student) on the teacher's probabilities q(·|s).
    Soft,
}

/// Mode `distill` (`[distill]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistillConfig {
    /// A DIAYN run's checkpoint: its policy generates the data, its discriminator is the teacher.
    pub teacher: Option<PathBuf>,
    /// One student per width, each `depth` hidden layers of that width.
    pub widths: Vec<usize>,
    pub depth: usize,
    pub labels: Labels,
    /// Samples per skill collected before the first student update (skills taken in turn).
    pub samples_per_skill: usize,
}

impl Default for DistillConfig {
    fn default() -> Self {
        DistillConfig { teacher: None, widths: vec![20, 300], depth: 2, labels: Labels::Hard, samples_per_skill: 1000 }
    }
}

impl ModeRules for DistillConfig {
    fn objective(&self) -> ObjectiveKind<'_> {
        ObjectiveKind::Distill(self)
    }

    fn validate(&self, _config: Common<'_>) -> Result<(), String> {
        if self.teacher.is_none() {
            return Err("mode distill needs distill.teacher (a DIAYN run's checkpoint)".into());
        }
        if self.widths.is_empty() || self.widths.contains(&0) || self.depth == 0 {
            return Err("distill.widths must list positive widths and distill.depth be at least 1".into());
        }
        let mut w = self.widths.clone();
        w.sort_unstable();
        w.dedup();
        if w.len() != self.widths.len() {
            return Err("distill.widths must not repeat a width".into());
        }
        Ok(())
    }

    fn inputs_mut<'a>(&'a mut self, _retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        self.teacher.iter_mut().collect()
    }

    /// Every skill its share of the students' data.
    fn skills_in_turn(&self) -> bool {
        true
    }
}

impl ModeFile for DistillConfig {
    fn from_sections(sections: &mut ModeSections) -> Self {
        sections.distill.take().unwrap_or_default()
    }

    fn to_sections(&self, sections: &mut ModeSections) {
        sections.distill = Some(self.clone());
    }
}
