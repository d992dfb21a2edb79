//! Mode `distill`: student discriminators learn the skills of a frozen DIAYN run
//! (`distill.teacher`); no SAC update.

use super::{Input, ModeRules};
use crate::config::Config;

pub struct Distill;

impl ModeRules for Distill {
    fn validate(&self, config: &Config) -> Result<(), String> {
        let d = &config.distill;
        if d.teacher.is_none() {
            return Err("mode distill needs distill.teacher (a DIAYN run's checkpoint)".into());
        }
        if d.widths.is_empty() || d.widths.contains(&0) || d.depth == 0 {
            return Err("distill.widths must list positive widths and distill.depth be at least 1".into());
        }
        let mut w = d.widths.clone();
        w.sort_unstable();
        w.dedup();
        if w.len() != d.widths.len() {
            return Err("distill.widths must not repeat a width".into());
        }
        Ok(())
    }

    fn inputs(&self) -> &'static [Input] {
        &[Input::DistillTeacher]
    }

    /// Every skill its share of the students' data.
    fn skills_in_turn(&self) -> bool {
        true
    }
}
