//! What each learner mode adds to SAC, one module per mode: what it loads and builds at the
//! start, where each minibatch's reward comes from (and what else trains on it), when updates may
//! start, what it keeps in a checkpoint, and what its validation scores. `build` is the one place
//! the learner lists modes; the learner, its checkpoint and the run loop reach a mode only through
//! [`Objective`] — but for the fine-tuning modes' skill scoring (`finetune::resolve`), which fills
//! in the config's assignment when a run claims its directory, before anything is built.

pub mod curriculum;
pub mod diayn;
pub mod distill;
pub mod finetune;
pub mod task;

use std::borrow::Cow;
use std::path::Path;

use anyhow::Result;
use common::checkpoint::Checkpoint;
use common::config::Config;
use common::mode::ObjectiveKind;
use common::sim::env::EnvSpec;
use common::sim::tasks::Task;
use rand_chacha::ChaCha8Rng;
use serde_json::{Map, Value};

use crate::discriminator::Discriminator;
use crate::eval::EvalResult;
use crate::replay::Batch;
use crate::sac::{Sac, SacNets};
use crate::stored::Counters;

/// What one update measured, each statistic under its metric name (`common::metrics`), as the
/// part that computed it names it (`SacLosses::named`, `DiscStats::named`, …): an epoch sums
/// whatever names arrive, so a new statistic is one more entry here and nowhere else.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats(pub Vec<(Cow<'static, str>, f32)>);

impl UpdateStats {
    /// Statistics `named`, in order.
    pub fn of<N: Into<Cow<'static, str>>>(named: impl IntoIterator<Item = (N, f32)>) -> Self {
        UpdateStats(named.into_iter().map(|(n, v)| (n.into(), v)).collect())
    }

    /// These, then `named`.
    pub fn and<N: Into<Cow<'static, str>>>(mut self, named: impl IntoIterator<Item = (N, f32)>) -> Self {
        self.0.extend(named.into_iter().map(|(n, v)| (n.into(), v)));
        self
    }

    /// The value reported under `name`, if any.
    pub fn get(&self, name: &str) -> Option<f32> {
        self.0.iter().find(|(n, _)| n == name).map(|&(_, v)| v)
    }
}

/// The mode of `config`, built: what it needs from earlier stages is loaded, and what it starts
/// from is written into `nets` (a pre-trained policy, its critics). `rng` is the learner's
/// initialisation stream, drawn after the SAC networks.
pub fn build(config: &Config, nets: &mut SacNets, rng: &mut ChaCha8Rng) -> Result<Box<dyn Objective>> {
    Ok(match config.mode.rules().objective() {
        ObjectiveKind::TaskReward => Box::new(task::TaskReward),
        ObjectiveKind::Diayn => Box::new(diayn::Diayn::new(config, rng)),
        ObjectiveKind::Frozen => Box::new(curriculum::Curriculum::load(config)?),
        ObjectiveKind::Distill(settings) => Box::new(distill::Distillation::new(config, settings, nets, rng)?),
        ObjectiveKind::FineTune(settings) => Box::new(finetune::FineTune::new(config, settings, nets)?),
    })
}

pub trait Objective: Send {
    /// One gradient step on `batch`: SAC's with this mode's rewards, and whatever else trains.
    fn update(&mut self, sac: &mut Sac, batch: &Batch, pool: Option<&rayon::ThreadPool>) -> UpdateStats;

    /// Transitions the replay buffer holds before the first update.
    fn warm_up(&self, config: &Config) -> usize {
        config.sac.min_replay
    }

    /// After `epochs_done` complete epochs: `Some(stage)` when the reward moves to a new stage.
    fn end_epoch(&mut self, _epochs_done: usize) -> Option<usize> {
        None
    }

    /// What it trains, into the learner's checkpoint (tensors in `c`, Adam headers in `adam`).
    fn save(&self, _c: &mut Checkpoint, _adam: &mut Map<String, Value>) {}

    /// Back from a checkpoint `save` wrote, of a run `counters` far.
    fn restore(&mut self, _c: &Checkpoint, _path: &Path, _counters: &Counters) -> Result<()> {
        Ok(())
    }

    /// Files later stages read, written beside every checkpoint.
    fn save_files(&self, _dir: &Path, _env: &EnvSpec) -> Result<()> {
        Ok(())
    }

    /// The discriminators validation scores the policy on; the first (the one shaping the
    /// reward now) gives the headline.
    fn discriminators(&self) -> Vec<&Discriminator> {
        Vec::new()
    }

    /// The tasks validation scores: the config's `task` (HERF: its assignment's tasks).
    fn validation_tasks(&self, config: &Config) -> Result<Vec<Task>> {
        finetune::validated_tasks(config)
    }

    /// Per validated skill, the return `eval/return` averages: on the first discriminator if
    /// there is one, else on the first task.
    fn headline(&self, r: &EvalResult) -> Vec<f64> {
        r.disc_return.first().unwrap_or(&r.task_return[0]).clone()
    }

    /// The mode's own `eval/*` fields.
    fn validation_metrics(&self, _r: &EvalResult, _m: &mut Map<String, Value>) {}
}
