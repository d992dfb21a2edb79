//! Modes `retrain` and `curriculum`: frozen discriminators that take turns shaping the reward.
//! `retrain` is the one-stage case (the original DIAYN discriminator throughout). A curriculum
//! of k stages switches to discriminator i once `switch_epochs[i-1]` epochs are complete — the
//! thesis's schedule is [20-wide student, original] with a switch at 500.

use std::path::Path;

use anyhow::Result;
use common::checkpoint::Checkpoint;
use common::config::Config;
use serde_json::{Map, Value, json};

use crate::discriminator::Discriminator;
use crate::eval::EvalResult;
use crate::objective::UpdateStats;
use crate::replay::Batch;
use crate::sac::Sac;
use crate::stored::Counters;
use crate::stored::load_discriminator;

use super::Objective;

/// The stage that shapes the reward after `epochs_done` completed epochs.
pub fn stage_at(switch_epochs: &[usize], epochs_done: usize) -> usize {
    switch_epochs.iter().filter(|&&e| e <= epochs_done).count()
}

pub struct Curriculum {
    stages: Vec<Discriminator>,
    switch_epochs: Vec<usize>,
    current: usize,
    /// The original DIAYN discriminator every validation is also scored on.
    original: Discriminator,
    log_q_min: f32,
}

impl Curriculum {
    /// Retrain: [retrain.discriminator]. Curriculum: its discriminators, validated on
    /// `retrain.discriminator` if given, else on the last stage.
    pub fn load(config: &Config) -> Result<Self> {
        let name = config.mode.name();
        let Some((paths, switch_epochs)) = config.mode.rules().frozen_schedule(config.common()) else {
            anyhow::bail!("mode {name} trains on no frozen discriminator")
        };
        let stages = paths.iter().map(|p| load_discriminator(p, config)).collect::<Result<Vec<_>>>()?;
        let Some(last) = stages.last() else { anyhow::bail!("mode {name}: no frozen discriminator is named") };
        // Scored on `retrain.discriminator` if given (read again only if it is not the last stage).
        let original = match &config.retrain.discriminator {
            Some(p) if paths.last() != Some(p) => load_discriminator(p, config)?,
            _ => last.clone(),
        };
        Ok(Curriculum { stages, switch_epochs, current: 0, original, log_q_min: config.retrain.log_q_min() })
    }
}

impl Objective for Curriculum {
    /// SAC on the current stage's log q, clamped at `log_q_min`; the discriminator stays frozen.
    fn update(&mut self, sac: &mut Sac, batch: &Batch, pool: Option<&rayon::ThreadPool>) -> UpdateStats {
        let (log_q_min, mut stats) = (self.log_q_min, None);
        let (disc, out) = (&mut self.stages[self.current], &mut stats);
        let losses = sac.update(
            batch,
            move || {
                let (rewards, s) = disc.score_frozen(&batch.obs, &batch.skills, log_q_min);
                *out = Some(s);
                rewards
            },
            pool,
        );
        UpdateStats::of(losses.named()).and(stats.iter().flat_map(|s| s.named()))
    }

    /// Moves to the stage for `epochs_done`; returns the new stage index if it changed.
    fn end_epoch(&mut self, epochs_done: usize) -> Option<usize> {
        let stage = stage_at(&self.switch_epochs, epochs_done);
        (stage != self.current).then(|| {
            self.current = stage;
            stage
        })
    }

    /// The stage shaping the reward, for the record (stages are loaded again from their files).
    fn save(&self, c: &mut Checkpoint, _: &mut Map<String, Value>) {
        c.push("disc", &self.stages[self.current].params);
    }

    fn restore(&mut self, _: &Checkpoint, _: &Path, counters: &Counters) -> Result<()> {
        self.current = stage_at(&self.switch_epochs, counters.epochs as usize);
        Ok(())
    }

    /// The current stage, then the original.
    fn discriminators(&self) -> Vec<&Discriminator> {
        vec![&self.stages[self.current], &self.original]
    }

    fn validation_metrics(&self, r: &EvalResult, m: &mut Map<String, Value>) {
        use common::metrics::*;
        m.insert(EVAL_STAGE.into(), json!(self.current));
        m.insert(EVAL_ORIGINAL_RETURN.into(), json!(EvalResult::mean(&r.disc_return[1])));
        m.insert(EVAL_ORIGINAL_RETURN_PER_SKILL.into(), json!(r.disc_return[1]));
        m.insert(EVAL_ORIGINAL_ACCURACY.into(), json!(r.disc_accuracy[1]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_switch_after_their_epochs() {
        // The thesis: 500 epochs on the student, then the original.
        assert_eq!(stage_at(&[500], 0), 0);
        assert_eq!(stage_at(&[500], 499), 0);
        assert_eq!(stage_at(&[500], 500), 1);
        assert_eq!(stage_at(&[500], 1000), 1);
        // 20 → 80 → 300 → original.
        let sw = [100, 200, 300];
        let stages: Vec<usize> = [0, 99, 100, 199, 200, 299, 300, 999].iter().map(|&e| stage_at(&sw, e)).collect();
        assert_eq!(stages, [0, 0, 1, 1, 2, 2, 3, 3]);
        assert_eq!(stage_at(&[], 5), 0);
    }
}
