//! One experiment run, as `launcher run` and every pipeline stage do it: prepare the run
//! directory (fine-tuning modes score their skills here), then run inline or with N actor
//! processes, showing progress.

use std::path::Path;

use anyhow::Result;
use common::config::Config;

use crate::{progress, supervise};

/// `actors = None` runs everything in this process (`--inline`).
pub fn run(config: &Config, dir: &Path, actors: Option<u32>) -> Result<()> {
    let config = learner::run::prepare(dir, config)?;
    eprintln!("run directory: {}", dir.display());
    let epochs = config.train.epochs;
    let bar = progress::Progress::new(epochs);
    let mut show = |m: &serde_json::Map<String, serde_json::Value>| bar.epoch(m, epochs);
    match actors {
        None => {
            let summary = learner::run::run_inline(&config, dir, &mut show)?;
            bar.finish();
            println!("{}", serde_json::to_string(&summary)?);
        }
        Some(n) => {
            let status = supervise::run(dir, n, &mut show)?;
            bar.finish();
            anyhow::ensure!(status.success(), "learner failed ({status}); see the messages above");
            println!("{}", std::fs::read_to_string(dir.join(learner::run::SUMMARY_FILE))?.trim());
        }
    }
    Ok(())
}
