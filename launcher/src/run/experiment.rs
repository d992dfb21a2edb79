//! One experiment run, as `launcher run` and every pipeline stage do it: claim the run directory
//! (a new one is prepared — fine-tuning modes score their skills here; an unfinished run of the
//! same config is resumed; a finished one is reported and left alone), then run inline or with N
//! actor processes, showing progress. A run stopped by Ctrl-C/SIGTERM returns `stop::Interrupted`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use common::config::Config;

use crate::run::progress;
use crate::run::supervise;
use crate::stop;

/// `actors = None` runs everything in this process (`--inline`).
pub fn run(config: &Config, dir: &Path, actors: Option<u32>) -> Result<()> {
    if let Some(n) = actors {
        // The versions actors may still act with live in shared memory: bounded before anything is made.
        let schedule = common::ipc::policy_lag::Schedule::new(config, n);
        let kept = schedule.versions_kept();
        anyhow::ensure!(
            kept <= common::ipc::policy_lag::MAX_VERSIONS_KEPT,
            "train.policy_lag {} with train.weights_every {} and {n} actors of {} envs keeps {kept} policy versions in shared memory, more than {}: raise train.weights_every",
            schedule.lag,
            schedule.every,
            schedule.envs,
            common::ipc::policy_lag::MAX_VERSIONS_KEPT
        );
    }
    let stop = stop::flag()?;
    let (config, lock) = match learner::run_dir::claim(dir, config)? {
        learner::run_dir::Claim::Run(config, lock) => (*config, lock),
        learner::run_dir::Claim::Finished(summary) => {
            common::say!("{}: finished; nothing to do", dir.display());
            common::say_out!("{}", serde_json::from_str::<serde_json::Value>(&summary)?);
            return Ok(());
        }
    };
    let config = learner::objective::finetune::assigned_in(dir, config)?;
    common::say!("run directory: {}", dir.display());
    let epochs = config.train.epochs;
    let bar = progress::Progress::new(epochs);
    let mut show = |m: &serde_json::Map<String, serde_json::Value>| bar.epoch(m, epochs);
    let status = match actors {
        None => {
            let summary = actor::inline::run_inline(&config, dir, &mut show, stop)?;
            bar.finish();
            common::say_out!("{}", serde_json::to_string(&summary)?);
            summary.status
        }
        Some(n) => {
            let status = supervise::run(dir, n, &lock, &mut show)?;
            bar.finish();
            anyhow::ensure!(status.success(), "learner failed ({status}); see the messages above");
            let text = common::files::read_text(dir.join(learner::run_dir::SUMMARY_FILE))?;
            common::say_out!("{}", text.trim());
            let summary: serde_json::Value = serde_json::from_str(&text)?;
            serde_json::from_value(summary["status"].clone())?
        }
    };
    if status == learner::run_dir::Status::Interrupted {
        let signal = stop::requested().unwrap_or(signal_hook::consts::SIGTERM);
        let hint = format!("{} holds its last checkpoint and summary.json with status \"interrupted\"", dir.display());
        return Err(stop::Interrupted { what: "the run".into(), hint, signal }.into());
    }
    Ok(())
}

/// `launcher run`: run an experiment config (see configs/): a learner process and N actor
/// processes, or everything in one process with --inline.
#[derive(clap::Args)]
pub struct RunArgs {
    config: PathBuf,
    /// Actor processes (distributed mode).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=16))]
    actors: u32,
    /// Actor loop and learner in one process, no IPC; bit-identical for the same seed.
    #[arg(long)]
    inline: bool,
    /// Where the run's files go (default: runs/<config name>-<unix time>); must be new or empty.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Override a config value, e.g. --set sac.alpha=0.2 --set train.epochs=5.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

impl RunArgs {
    pub fn run(self) -> Result<()> {
        let config = Config::load(&self.config, &self.sets)?;
        let dir = self.run_dir.unwrap_or_else(|| learner::run_dir::default_run_dir(&self.config));
        run(&config, &dir, (!self.inline).then_some(self.actors))
    }
}
