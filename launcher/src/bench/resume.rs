//! `launcher bench-resume`: what resuming a run costs — writing N transitions to MCAP as a run
//! does, rebuilding the replay buffer from that log (as `RunLoop::open` does on resume), and
//! writing, reading and restoring a checkpoint of the config's learner.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use common::config::Config;
use common::logs::mcap_log::McapLog;

pub struct ResumeCost {
    transitions: u64,
    mcap_bytes: u64,
    log_s: f64,
    rebuild_s: f64,
    checkpoint_bytes: u64,
    checkpoint_write_s: f64,
    checkpoint_restore_s: f64,
}

/// Measures in `scratch` (created, then removed): the config's actor loop with uniform random
/// actions makes `transitions` real transitions for the log.
pub fn bench(config: &Config, transitions: u64, scratch: &Path) -> Result<ResumeCost> {
    std::fs::create_dir_all(scratch).with_context(|| format!("{}", scratch.display()))?;
    let mut config = config.clone();
    config.sac.random_steps = transitions as usize;
    let mut actor = actor::worker::ActorLoop::new(&config, 0, config.seed)?;
    let params = vec![0.0; actor.policy().num_params()];
    let path = common::logs::mcap_log::log_file(scratch, 0);
    let start = Instant::now();
    let mut log = McapLog::create(&path, 0, &config.env)?;
    let mut n = 0u64;
    while n < transitions {
        actor.step(&params, 0, |t| {
            if n < transitions {
                log.transition(t, n);
                n += 1;
            }
        })?;
    }
    log.sync().map_err(|e| anyhow::anyhow!(e))?;
    let log_s = start.elapsed().as_secs_f64();
    log.finish().map_err(|e| anyhow::anyhow!(e))?;
    let mcap_bytes = std::fs::metadata(&path)?.len();

    let (o, a) = (common::sim::env::obs_dim(&config.env), common::sim::env::act_dim(config.env.kind));
    let start = Instant::now();
    let mut replay = learner::replay::ReplayBuffer::new(o, a, config.sac.replay_capacity);
    learner::run::rebuild_replay(scratch, &mut replay, transitions, learner::run::LogFingerprint::new(&config))?;
    let rebuild_s = start.elapsed().as_secs_f64();
    anyhow::ensure!(replay.len() as u64 == transitions.min(config.sac.replay_capacity as u64), "replay not rebuilt");

    let learner = learner::agent::Learner::new(&config)?;
    let ckpt = scratch.join("checkpoint.ckpt");
    let start = Instant::now();
    learner::checkpoint::save(&learner, &ckpt)?;
    let checkpoint_write_s = start.elapsed().as_secs_f64();
    let checkpoint_bytes = std::fs::metadata(&ckpt)?.len();
    let start = Instant::now();
    let back = learner::checkpoint::load(&ckpt, &config)?;
    let checkpoint_restore_s = start.elapsed().as_secs_f64();
    anyhow::ensure!(back.sac.nets == learner.sac.nets, "checkpoint round trip");
    std::fs::remove_dir_all(scratch)?;
    Ok(ResumeCost {
        transitions,
        mcap_bytes,
        log_s,
        rebuild_s,
        checkpoint_bytes,
        checkpoint_write_s,
        checkpoint_restore_s,
    })
}

/// `launcher bench-resume`: what resuming costs: logging N transitions to MCAP, rebuilding the
/// replay buffer from them, writing and restoring the config's checkpoint.
#[derive(clap::Args)]
pub struct BenchResumeArgs {
    /// An experiment config (its env, networks and replay capacity).
    config: PathBuf,
    #[arg(long, default_value_t = 1_000_000)]
    transitions: u64,
    /// Scratch directory (removed afterwards).
    #[arg(long, default_value = "runs/bench-resume")]
    scratch: PathBuf,
}

impl BenchResumeArgs {
    pub fn run(self) -> Result<()> {
        let cfg = Config::load(&self.config, &[])?;
        let c = bench(&cfg, self.transitions, &self.scratch)?;
        let mb = |b: u64| b as f64 / 1e6;
        common::out!(
            "{} transitions: MCAP {:.1} MB written in {:.2} s ({:.0}/s); replay rebuilt in {:.2} s ({:.0}/s)",
            c.transitions,
            mb(c.mcap_bytes),
            c.log_s,
            c.transitions as f64 / c.log_s,
            c.rebuild_s,
            c.transitions as f64 / c.rebuild_s
        )?;
        common::out!(
            "checkpoint: {:.2} MB, written in {:.3} s (with fsync), read and restored in {:.3} s",
            mb(c.checkpoint_bytes),
            c.checkpoint_write_s,
            c.checkpoint_restore_s
        )?;
        Ok(())
    }
}
