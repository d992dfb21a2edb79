//! The evaluator process of the distributed mode (`learner --evaluate --run-dir DIR`): the
//! epoch-end validations, off the learner's critical path. At the end of a validated epoch the
//! learner writes a snapshot of itself (`eval/epoch<N>.ckpt`: policy, critics, discriminators, the
//! curriculum's stage) and trains on; the evaluator validates each snapshot as the learner would
//! have (`Learner::validate`, the same seed) and writes the result (`eval/epoch<N>.json`, atomically);
//! the learner then writes that epoch's metrics line, lines staying in epoch order. Snapshots are
//! removed once no checkpoint names their epoch as pending, so a validation is redone from its
//! snapshot after any kill: none is ever lost, and the result does not depend on when it ran.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use common::checkpoint::Checkpoint;
use common::config::Config;
use common::files::write_atomic;
use serde_json::{Map, Value, json};

/// The folder of a run's snapshots and results.
pub fn eval_dir(dir: &Path) -> PathBuf {
    dir.join("eval")
}

pub fn snapshot_file(dir: &Path, epoch: u64) -> PathBuf {
    eval_dir(dir).join(format!("epoch{epoch}.ckpt"))
}

pub fn result_file(dir: &Path, epoch: u64) -> PathBuf {
    eval_dir(dir).join(format!("epoch{epoch}.json"))
}

/// The epochs with a snapshot, oldest first.
pub fn snapshots(dir: &Path) -> Vec<u64> {
    let mut epochs: Vec<u64> = std::fs::read_dir(eval_dir(dir))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.strip_prefix("epoch")?.strip_suffix(".ckpt")?.parse().ok())
        .collect();
    epochs.sort_unstable();
    epochs
}

/// Epochs whose snapshot has no result yet: the evaluator's work.
pub fn pending(dir: &Path) -> Vec<u64> {
    snapshots(dir).into_iter().filter(|&e| !result_file(dir, e).exists()).collect()
}

/// Validates the snapshot of `epoch` as the run would have at that epoch's end.
pub fn validate_snapshot(config: &Config, dir: &Path, epoch: u64) -> Result<Map<String, Value>> {
    let path = snapshot_file(dir, epoch);
    let c = Checkpoint::read(&path).with_context(|| format!("{}: the validation snapshot", path.display()))?;
    let learner = crate::checkpoint::restore(&c, &path, config)?;
    let skills = common::plan::Plan::new(config)?.skills;
    let started = Instant::now();
    let mut m = learner.validate(&skills, common::seeds::validation(config.seed, epoch))?;
    m.insert(common::metrics::EVAL_S.into(), json!(started.elapsed().as_secs_f64()));
    Ok(m)
}

/// The evaluator's loop: validates every pending snapshot, oldest first, until it is killed (it
/// holds nothing that a kill could lose: results are written atomically).
pub fn run_evaluator(dir: &Path) -> Result<()> {
    let config = crate::run_dir::read_config(dir)?;
    common::say!("evaluator pid {}", std::process::id());
    loop {
        match pending(dir).first() {
            Some(&epoch) => {
                let m = validate_snapshot(&config, dir, epoch)?;
                let path = result_file(dir, epoch);
                write_atomic(&path, Value::Object(m).to_string().as_bytes())?;
            }
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}
