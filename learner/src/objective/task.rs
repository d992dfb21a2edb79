//! Mode `sac`: plain SAC on the transitions' task reward, no skills.

use crate::objective::UpdateStats;
use crate::replay::Batch;
use crate::sac::Sac;

use super::Objective;

pub struct TaskReward;

impl Objective for TaskReward {
    fn update(&mut self, sac: &mut Sac, batch: &Batch, pool: Option<&rayon::ThreadPool>) -> UpdateStats {
        UpdateStats::of(sac.update(batch, || &batch.rewards, pool).named())
    }
}
