//! `launcher pipeline` and its hidden per-stage form `launcher pipeline-stage`: the flags, and
//! which part of the pipeline each use reaches — the stages' states (`slurm::status`), the plan
//! (`plan`), Slurm jobs (`slurm::submit`) or the local run (`run_stages`).

use std::path::PathBuf;

use anyhow::Result;

use crate::args::Executor;
use crate::pipeline::Pipeline;
use crate::pipeline::stages::{lock, run, run_stage};

/// `launcher pipeline`: the thesis's chain per seed (DIAYN, distill, profile, retrain,
/// curriculum, distilled-only, fine-tuning, HERF), resuming at the first missing stage; writes
/// DIR/report.md.
#[derive(clap::Args)]
pub struct PipelineArgs {
    /// A pipeline config (see configs/quickstart.toml): an experiment config plus [pipeline].
    config: PathBuf,
    /// Seeds to run instead of pipeline.seeds, e.g. --seeds 0,1.
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Where the stages go (default: runs/<config name>); reused to resume.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Run only these stages (their inputs must be finished), e.g. --only retrain,distill.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Stages at once (each a process with its threads and actors); default: the cores over
    /// what one stage uses.
    #[arg(long, value_parser = crate::args::count::<1, 4096>)]
    jobs: Option<usize>,
    /// Print each stage's estimated cost (from rates measured by a short calibration run in
    /// DIR/plan-calibration), the critical path and the makespan, instead of running.
    #[arg(long, conflicts_with = "status")]
    plan: bool,
    /// With --plan: the core counts to give the makespan for (default: this machine's).
    #[arg(long, value_delimiter = ',', requires = "plan", value_parser = crate::args::count::<1, 1_000_000>)]
    cores: Vec<usize>,
    /// local: run the stages here; slurm: submit each stage as an sbatch job and return.
    #[arg(long, value_enum, default_value = "local")]
    executor: Executor,
    #[command(flatten)]
    slurm: crate::pipeline::slurm::SlurmOptions,
    /// Print every stage's state (done, running, queued, interrupted, failed) and exit.
    #[arg(long)]
    status: bool,
}

impl PipelineArgs {
    /// Whether this use runs stages here or submits them (not --status or --plan).
    pub fn must_finish(&self) -> bool {
        !self.status && !self.plan
    }

    pub fn run(self) -> Result<()> {
        crate::args::distinct("--only", &self.only)?;
        crate::args::distinct("--cores", &self.cores)?;
        let p = Pipeline::load(&self.config, self.seeds)?;
        let root = self.run_dir.unwrap_or_else(|| Pipeline::default_dir(&self.config));
        if self.status {
            for (stage, state) in crate::pipeline::slurm::status(&p, &root)? {
                common::out!("{stage}: {state}")?;
            }
            return Ok(());
        }
        if self.plan {
            let here = std::thread::available_parallelism().map_or(1, |n| n.get());
            let cores = if self.cores.is_empty() { vec![here] } else { self.cores };
            return crate::pipeline::cost::print(&p, &root, &cores);
        }
        match self.executor {
            Executor::Slurm => {
                let _lock = lock(&root)?;
                p.prepare(&root, &self.only)?;
                crate::pipeline::slurm::submit(&p, &self.config, &root, &self.only, &self.slurm)
            }
            Executor::Local => run(&p, &root, &self.only, self.jobs.unwrap_or_else(|| p.default_jobs())),
        }
    }
}

/// `launcher pipeline-stage` (hidden): one stage of a pipeline, what `pipeline --jobs N` and the
/// Slurm jobs start per stage.
#[derive(clap::Args)]
pub struct PipelineStageArgs {
    config: PathBuf,
    #[arg(long)]
    run_dir: PathBuf,
    #[arg(long)]
    seed: u64,
    #[arg(long)]
    stage: String,
}

impl PipelineStageArgs {
    pub fn run(self) -> Result<()> {
        let p = Pipeline::load(&self.config, Some(vec![self.seed]))?;
        let stage = p.stages().into_iter().find(|s| s.name == self.stage);
        let stage = stage.ok_or_else(|| anyhow::anyhow!("no stage {}", self.stage))?;
        run_stage(&p, &self.run_dir, self.seed, &stage)
    }
}
