//! `launcher`: the user's single entry point. Parses flags and dispatches; the work lives in the
//! `common`, `actor` and `learner` libraries and this crate's modules (pipeline, scheduling, Slurm,
//! reports, inspection, benchmarks).

mod args;
mod bench;
mod pipeline;
mod report;
mod run;
mod stop;
mod tools;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "launcher", version, about = "DIAYN / distilled-discriminator curriculum experiments")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// One variant per subcommand; its flags and its handler (`run`) live with the work, in the
/// module named.
#[derive(Subcommand)]
enum Command {
    /// Run an experiment config (see configs/): a learner process and N actor processes, or
    /// everything in one process with --inline.
    Run(run::experiment::RunArgs),
    /// The thesis's chain per seed (DIAYN, distill, profile, retrain, curriculum, distilled-only,
    /// fine-tuning, HERF), resuming at the first missing stage; writes DIR/report.md.
    Pipeline(pipeline::command::PipelineArgs),
    /// One stage of a pipeline (what `pipeline --jobs N` starts per stage).
    #[command(hide = true)]
    PipelineStage(pipeline::command::PipelineStageArgs),
    /// A grid of settings × seeds of one experiment config, each an inline run (--jobs at once,
    /// finished runs reused, cut ones resumed); writes DIR/report.md with a row per arm.
    Sweep(run::sweep::SweepArgs),
    /// Rewrite a pipeline's report.md and plots from what its stages have written so far.
    Report(report::ReportArgs),
    /// What a run's MCAP log holds: channels, transitions per actor, episodes, skills, policy lag.
    Inspect(tools::inspect::InspectArgs),
    /// The deterministic action of a checkpoint's policy on one observation, as JSON.
    Act(tools::act::ActArgs),
    /// A discriminator's log q(z|s) on one observation (a DIAYN checkpoint or a distilled
    /// student's file), as JSON.
    Discriminate(tools::discriminate::DiscriminateArgs),
    /// Validate a checkpoint's agent as its run does (every skill's deterministic rollout, scored
    /// on a discriminator and the env's reward), without training it; one JSON object.
    Evaluate(tools::evaluate::EvaluateArgs),
    /// Plot per-epoch metrics of one or more runs against env steps (SVG).
    Plot(tools::plot::PlotArgs),
    /// SAC learning over seeds beside a peer's: runs CONFIG for each seed (inline, --jobs at once)
    /// into OUT/runs/LABEL/, takes --peer CSVs into OUT/peers/, writes OUT/README.md and curves.svg.
    BenchLearning(bench::learning::BenchLearningArgs),
    /// Random-policy episodes on one env; prints env steps/s and episode returns.
    Rollout(tools::rollout::RolloutArgs),
    /// Draw each skill's deterministic rollout offscreen (MuJoCo's renderer through EGL): an
    /// animated GIF per rollout and a contact sheet PNG, one tile per skill, into OUT.
    Render(tools::render::RenderArgs),
    /// Re-simulate a logged episode from its logged reset state and actions and check that it
    /// reproduces the logged observations, rewards and end exactly; --out draws it to a GIF.
    Replay(tools::resimulate::ReplayArgs),
    /// Replay actions from an exact state and print one JSON line per step (see env_replay.rs).
    EnvReplay(tools::env_replay::EnvReplayArgs),
    /// Env steps/s with random actions next to raw mj_step throughput (× the frame skip) of the same model.
    BenchEnv(bench::env::BenchEnvArgs),
    /// iceoryx2 transitions/s and latency, and the time to broadcast the policy weights.
    BenchTransport(bench::transport::BenchTransportArgs),
    /// Actor-loop env steps/s with batched policy inference vs the raw env, half_cheetah DIAYN shapes.
    BenchActor(bench::transport::BenchActorArgs),
    /// What resuming costs: logging N transitions to MCAP, rebuilding the replay buffer from
    /// them, writing and restoring the config's checkpoint.
    BenchResume(bench::resume::BenchResumeArgs),
    /// Full DIAYN learner updates per second with the thesis's shapes.
    BenchLearner(bench::learner::BenchLearnerArgs),
}

impl Command {
    /// Whether this command must finish what it starts even if nobody reads its output: it trains
    /// (holds runs open until their checkpoints and summaries are written) or submits a chain of
    /// Slurm jobs. It then outlives a closed stderr or stdout (`common::logs::console`).
    fn must_finish(&self) -> bool {
        match self {
            Command::Run(_) | Command::PipelineStage(_) | Command::BenchLearning(_) => true,
            Command::Pipeline(a) => a.must_finish(),
            Command::Sweep(a) => a.must_finish(),
            // Each names itself: a new command says here whether it must outlive a closed pipe.
            Command::Report(_)
            | Command::Inspect(_)
            | Command::Act(_)
            | Command::Discriminate(_)
            | Command::Evaluate(_)
            | Command::Plot(_)
            | Command::Rollout(_)
            | Command::Render(_)
            | Command::Replay(_)
            | Command::EnvReplay(_)
            | Command::BenchEnv(_)
            | Command::BenchTransport(_)
            | Command::BenchActor(_)
            | Command::BenchResume(_)
            | Command::BenchLearner(_) => false,
        }
    }
}

fn main() -> ExitCode {
    // A closed pipe ends a command that only prints quietly, as for any Unix tool (`launcher …
    // | head -1`); one that trains or submits ignores it and goes on to save its results.
    common::logs::console::end_on_closed_pipe();
    let cli = Cli::parse();
    if cli.command.must_finish() {
        common::logs::console::outlive_closed_pipe();
    }
    common::sim::mujoco_log::install();
    common::nets::nn::flush_denormals();
    let done = match cli.command {
        Command::Run(a) => a.run(),
        Command::Pipeline(a) => a.run(),
        Command::PipelineStage(a) => a.run(),
        Command::Sweep(a) => a.run(),
        Command::Report(a) => a.run(),
        Command::Inspect(a) => a.run(),
        Command::Act(a) => a.run(),
        Command::Discriminate(a) => a.run(),
        Command::Evaluate(a) => a.run(),
        Command::Plot(a) => a.run(),
        Command::BenchLearning(a) => a.run(),
        Command::Rollout(a) => a.run(),
        Command::Render(a) => a.run(),
        Command::Replay(a) => a.run(),
        Command::EnvReplay(a) => a.run(),
        Command::BenchEnv(a) => a.run(),
        Command::BenchTransport(a) => a.run(),
        Command::BenchActor(a) => a.run(),
        Command::BenchResume(a) => a.run(),
        Command::BenchLearner(a) => a.run(),
    };
    match done {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            common::say!("error: {e:#}");
            match e.downcast_ref::<stop::Interrupted>() {
                Some(i) => ExitCode::from(i.exit_code()),
                None => ExitCode::FAILURE,
            }
        }
    }
}
