//! `launcher bench-learner`: full DIAYN learner updates per second with the thesis's shapes, or
//! from a run's checkpoint (its config, state and data).

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct BenchLearnerArgs {
    #[arg(long, default_value_t = 1, value_parser = crate::args::count::<1, 1024>)]
    threads: usize,
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// 1 = one Q network (the reference), 2 = twin Q (default 1; a checkpoint has its own).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2), conflicts_with = "checkpoint")]
    q_nets: Option<u8>,
    /// Start from this learner checkpoint (its config and state) instead of fresh networks.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// With --checkpoint: random transitions instead of the run's own (its MCAP log).
    #[arg(long, requires = "checkpoint")]
    random_data: bool,
}

impl BenchLearnerArgs {
    pub fn run(self) -> Result<()> {
        let threads = self.threads;
        if let Some(path) = self.checkpoint {
            let (r, data) = learner::bench::bench_checkpoint(&path, threads, !self.random_data, self.seconds)?;
            common::out!(
                "rust threads={threads} checkpoint={} data={data} updates={} updates_per_s={:.1}",
                path.display(),
                r.updates,
                r.updates_per_s()
            )?;
            return Ok(());
        }
        let q_nets = self.q_nets.unwrap_or(1);
        let config = learner::bench::diayn_config(threads, q_nets as usize);
        let r = learner::bench::bench_updates(&config, self.seconds);
        common::out!(
            "rust threads={threads} q_nets={q_nets} batch={} updates={} updates_per_s={:.1}",
            config.sac.batch_size,
            r.updates,
            r.updates_per_s()
        )?;
        Ok(())
    }
}
