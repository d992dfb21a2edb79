//! `launcher`: the user's single entry point. Parses flags and dispatches; the work lives in the
//! `common`, `actor` and `learner` libraries and this crate's modules (pipeline, scheduling, Slurm,
//! reports, inspection, benchmarks).

mod act;
mod bench_env;
mod bench_learning;
mod bench_resume;
mod bench_transport;
mod env_replay;
mod experiment;
mod herf_mean;
mod inspect;
mod pipeline;
mod plan;
mod plot;
mod progress;
mod render;
mod replay;
mod report;
mod run_stages;
mod schedule;
mod slurm;
mod stop;
mod supervise;

use std::path::PathBuf;
use std::process::ExitCode;

use actor::rollout::{RandomPolicy, run_episodes};
use clap::{Args, Parser, Subcommand, ValueEnum};
use common::env::{Env, EnvKind, EnvSpec, ObsLayout, RewardForm};

#[derive(Parser)]
#[command(name = "launcher", version, about = "DIAYN / distilled-discriminator curriculum experiments")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run an experiment config (see configs/): a learner process and N actor processes, or
    /// everything in one process with --inline.
    Run {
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
    },
    /// The thesis's chain per seed (DIAYN, distill, profile, retrain, curriculum, distilled-only,
    /// fine-tuning, HERF), resuming at the first missing stage; writes DIR/report.md.
    Pipeline {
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
        #[arg(long)]
        jobs: Option<usize>,
        /// Print each stage's estimated cost (from rates measured by a short calibration run in
        /// DIR/plan-calibration), the critical path and the makespan, instead of running.
        #[arg(long)]
        plan: bool,
        /// With --plan: the core counts to give the makespan for (default: this machine's).
        #[arg(long, value_delimiter = ',')]
        cores: Vec<usize>,
        /// local: run the stages here; slurm: submit each stage as an sbatch job and return.
        #[arg(long, value_enum, default_value = "local")]
        executor: Executor,
        /// With --executor slurm: the partition and account of the jobs.
        #[arg(long)]
        partition: Option<String>,
        #[arg(long)]
        account: Option<String>,
        /// Print every stage's state (done, running, queued, interrupted, failed) and exit.
        #[arg(long)]
        status: bool,
    },
    /// One stage of a pipeline (what `pipeline --jobs N` starts per stage).
    #[command(hide = true)]
    PipelineStage {
        config: PathBuf,
        #[arg(long)]
        run_dir: PathBuf,
        #[arg(long)]
        seed: u64,
        #[arg(long)]
        stage: String,
    },
    /// Rewrite a pipeline's report.md and plots from what its stages have written so far.
    Report {
        config: PathBuf,
        /// Report these seeds instead of pipeline.seeds, e.g. --seeds 0 (as the pipeline ran).
        #[arg(long, value_delimiter = ',')]
        seeds: Option<Vec<u64>>,
        #[arg(long)]
        run_dir: Option<PathBuf>,
    },
    /// What a run's MCAP log holds: channels, transitions per actor, episodes, skills, policy lag.
    Inspect {
        /// A run directory or an .mcap file.
        target: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Also write the (filtered) transitions as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        #[arg(long)]
        actor: Option<u32>,
        #[arg(long)]
        skill: Option<u32>,
        #[arg(long)]
        episode: Option<u64>,
    },
    /// The deterministic action of a checkpoint's policy on one observation, as JSON.
    Act {
        checkpoint: PathBuf,
        /// The observation, comma-separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
        obs: Vec<f64>,
        /// The skill input (policies with skills).
        #[arg(long, default_value_t = 0)]
        skill: u16,
    },
    /// Plot per-epoch metrics of one or more runs against env steps (SVG).
    Plot {
        #[arg(required = true)]
        run_dirs: Vec<PathBuf>,
        /// Metric names as in metrics.jsonl; one panel each.
        #[arg(long = "metric", default_value = common::metrics::EVAL_RETURN)]
        metrics: Vec<String>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "")]
        title: String,
    },
    /// SAC learning over seeds beside a peer's: runs CONFIG for each seed (inline, --jobs at once)
    /// into OUT/runs/LABEL/, takes --peer CSVs into OUT/peers/, writes OUT/README.md and curves.svg.
    BenchLearning {
        /// An experiment config to run (none: only rewrite the report from what OUT holds).
        config: Option<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        /// The arm's name (default: the config's file name).
        #[arg(long)]
        label: Option<String>,
        #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
        seeds: Vec<u64>,
        /// Env steps per run (sets train.epochs; default: the config's).
        #[arg(long)]
        steps: Option<usize>,
        /// Runs at once (one core each).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// A peer's per-episode CSVs for --seeds, in order: LABEL=FILE,FILE,... (scripts/peers/).
        #[arg(long = "peer", value_name = "LABEL=CSV,...")]
        peers: Vec<String>,
        /// The arm the table's ratio divides by (e.g. the peer's label).
        #[arg(long)]
        reference: Option<String>,
        #[arg(long, default_value = "SAC learning")]
        title: String,
        /// Cut every run at this many env steps in the table and curves.
        #[arg(long)]
        horizon: Option<u64>,
    },
    /// Random-policy episodes on one env; prints env steps/s and episode returns.
    Rollout {
        /// half_cheetah or ant.
        #[arg(long, default_value = "half_cheetah", value_parser = parse_env)]
        env: EnvKind,
        #[arg(long, default_value_t = 3)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        variant: VariantArgs,
    },
    /// Draw each skill's deterministic rollout offscreen (MuJoCo's renderer through EGL): an
    /// animated GIF per rollout and a contact sheet PNG, one tile per skill, into OUT.
    Render {
        /// A run directory (its newest checkpoint) or a learner checkpoint file.
        target: PathBuf,
        /// Skills to draw, e.g. --skills 0,7,12 (default: all).
        #[arg(long, value_delimiter = ',')]
        skills: Vec<u32>,
        /// Episodes per skill (a GIF each; the sheet shows the first), 1-100.
        #[arg(long, default_value_t = 1, value_parser = count::<1, 100>)]
        episodes: usize,
        /// Episode length (default: the run's validation length).
        #[arg(long)]
        steps: Option<u32>,
        /// Frame size, WIDTHxHEIGHT.
        #[arg(long, default_value = "240x180", value_parser = parse_size)]
        size: (u32, u32),
        /// A GIF frame every K env steps (0: the sheet only), up to 1000.
        #[arg(long, default_value_t = 4, value_parser = count::<0, 1000>)]
        gif_every: usize,
        /// Frames per sheet tile, 1-64.
        #[arg(long, default_value_t = 4, value_parser = count::<1, 64>)]
        tile_frames: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Re-simulate a logged episode from its logged reset state and actions and check that it
    /// reproduces the logged observations, rewards and end exactly; --out draws it to a GIF.
    Replay {
        /// A run directory (its MCAP files as one log) or an .mcap file.
        target: PathBuf,
        #[arg(long)]
        episode: u64,
        #[arg(long, default_value_t = 0)]
        actor: u32,
        /// Which of the actor's envs.
        #[arg(long, default_value_t = 0)]
        env_index: u32,
        /// Also draw the episode to this GIF.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Frame size of --out, WIDTHxHEIGHT.
        #[arg(long, default_value = "240x180", value_parser = parse_size)]
        size: (u32, u32),
        /// A frame of --out every K env steps, 1-1000.
        #[arg(long, default_value_t = 4, value_parser = count::<1, 1000>)]
        gif_every: usize,
        /// The MJCF model to re-simulate with, when the log's env names a model file (a log does
        /// not choose the files replay opens).
        #[arg(long)]
        model_path: Option<PathBuf>,
    },
    /// Replay actions from an exact state and print one JSON line per step (see env_replay.rs).
    EnvReplay {
        file: PathBuf,
        #[command(flatten)]
        variant: VariantArgs,
    },
    /// Env steps/s with random actions next to raw mj_step throughput (×5) of the same model.
    BenchEnv {
        /// Env steps per measurement.
        #[arg(long, default_value_t = 20_000)]
        steps: usize,
        /// Alternating wrapper/raw measurements; the best of each is reported.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
    },
    /// iceoryx2 transitions/s and latency, and the time to broadcast the policy weights.
    BenchTransport {
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
    },
    /// Actor-loop env steps/s with batched policy inference vs the raw env, half_cheetah DIAYN shapes.
    BenchActor {
        #[arg(long, default_value_t = 20_000)]
        steps: usize,
        /// Envs per actor to measure, e.g. --envs 64,256.
        #[arg(long, value_delimiter = ',', default_value = "1,4,16,64")]
        envs: Vec<usize>,
    },
    /// What resuming costs: logging N transitions to MCAP, rebuilding the replay buffer from
    /// them, writing and restoring the config's checkpoint.
    BenchResume {
        /// An experiment config (its env, networks and replay capacity).
        config: PathBuf,
        #[arg(long, default_value_t = 1_000_000)]
        transitions: u64,
        /// Scratch directory (removed afterwards).
        #[arg(long, default_value = "runs/bench-resume")]
        scratch: PathBuf,
    },
    /// Full DIAYN learner updates per second with the thesis's shapes.
    BenchLearner {
        #[arg(long, default_value_t = 1)]
        threads: usize,
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// 1 = one Q network (the reference), 2 = twin Q.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
        q_nets: u8,
        /// Start from this learner checkpoint (its config and state) instead of fresh networks.
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// With --checkpoint: random transitions instead of the run's own (its MCAP log).
        #[arg(long)]
        random_data: bool,
    },
}

/// `runs/<config name>`: a pipeline's default directory (stable, so a rerun resumes).
fn pipeline_dir(config: &std::path::Path) -> PathBuf {
    let stem = config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "pipeline".into());
    PathBuf::from("runs").join(stem)
}

fn parse_env(name: &str) -> Result<EnvKind, String> {
    EnvKind::from_name(name).map_err(|e| e.to_string())
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Executor {
    Local,
    Slurm,
}

#[derive(Clone, Copy, ValueEnum)]
/// An env variant's name: Gymnasium's v5 or the thesis's Ant-v1.
enum LayoutArg {
    V5,
    #[value(name = "ant_v1")]
    AntV1,
}

/// Departures from the default v5 semantics.
#[derive(Args)]
struct VariantArgs {
    /// MJCF file to load instead of the built-in model.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Observation layout (ant_v1 = the thesis's 111-value Ant observation).
    #[arg(long, value_enum, default_value = "v5")]
    obs_layout: LayoutArg,
    /// Multiplies the env's own reward.
    #[arg(long, default_value_t = 1.0)]
    reward_scale: f64,
    /// Reward form (ant_v1 = gym 0.7.4's Ant-v1 reward: subtree centre of mass, survive bonus on every step).
    #[arg(long, value_enum, default_value = "v5")]
    reward_form: LayoutArg,
}

impl VariantArgs {
    fn apply(&self, spec: &mut EnvSpec) {
        spec.model_path = self.model.clone();
        spec.obs_layout = match self.obs_layout {
            LayoutArg::V5 => ObsLayout::V5,
            LayoutArg::AntV1 => ObsLayout::AntV1,
        };
        spec.reward_scale = self.reward_scale;
        spec.reward_form = match self.reward_form {
            LayoutArg::V5 => RewardForm::V5,
            LayoutArg::AntV1 => RewardForm::AntV1,
        };
    }
}

fn main() -> ExitCode {
    // A closed pipe ends the command quietly, as for any Unix tool (`launcher … | head -1`): Rust
    // ignores SIGPIPE, and `println!` would then panic on the write.
    // SAFETY: restoring a signal's default disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    common::mujoco_log::install();
    common::nn::flush_denormals();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            match e.downcast_ref::<stop::Interrupted>() {
                Some(i) => ExitCode::from(i.exit_code()),
                None => ExitCode::FAILURE,
            }
        }
    }
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Run { config, actors, inline, run_dir, sets } => {
            let cfg = common::config::Config::load(&config, &sets)?;
            let dir = run_dir.unwrap_or_else(|| learner::run_dir::default_run_dir(&config));
            experiment::run(&cfg, &dir, (!inline).then_some(actors))?;
        }
        Command::Pipeline { config, seeds, run_dir, only, jobs, plan, cores, executor, partition, account, status } => {
            let p = pipeline::Pipeline::load(&config, seeds)?;
            let root = run_dir.clone().unwrap_or_else(|| pipeline_dir(&config));
            if status {
                for (stage, state) in slurm::status(&p, &root)? {
                    println!("{stage}: {state}");
                }
                return Ok(());
            }
            if executor == Executor::Slurm {
                let _lock = run_stages::lock(&root)?;
                p.prepare(&root, &only)?;
                return slurm::submit(&p, &config, &root, &only, &slurm::SlurmOptions { partition, account });
            }
            if plan {
                let here = std::thread::available_parallelism().map_or(1, |n| n.get());
                let cores = if cores.is_empty() { vec![here] } else { cores };
                return plan::print(&p, &run_dir.unwrap_or_else(|| pipeline_dir(&config)), &cores);
            }
            let jobs = match jobs {
                Some(0) => anyhow::bail!("--jobs must be at least 1"),
                Some(n) => n,
                None => p.default_jobs(),
            };
            run_stages::run(&p, &run_dir.unwrap_or_else(|| pipeline_dir(&config)), &only, jobs)?;
        }
        Command::PipelineStage { config, run_dir, seed, stage } => {
            let p = pipeline::Pipeline::load(&config, Some(vec![seed]))?;
            let s = p.stages().into_iter().find(|s| s.name == stage);
            let s = s.ok_or_else(|| anyhow::anyhow!("no stage {stage}"))?;
            run_stages::run_stage(&p, &run_dir, seed, &s)?;
        }
        Command::Report { config, seeds, run_dir } => {
            let p = pipeline::Pipeline::load(&config, seeds)?;
            let root = run_dir.unwrap_or_else(|| pipeline_dir(&config));
            anyhow::ensure!(root.is_dir(), "{}: no such pipeline directory", root.display());
            println!("{}", report::write(&root, &p)?.display());
        }
        Command::Inspect { target, json, csv, actor, skill, episode } => {
            let report = inspect::inspect(&target, &inspect::Filters { actor, skill, episode })?;
            if json {
                println!("{}", report.json());
            } else {
                report.print_text(&mut std::io::stdout().lock())?;
            }
            if let Some(csv) = csv {
                report.write_csv(&csv)?;
            }
            if report.json()["complete"] == false {
                eprintln!("warning: the MCAP file is truncated; the numbers above cover what was recovered");
            }
        }
        Command::BenchLearning {
            config,
            out,
            label,
            seeds,
            steps,
            jobs,
            mut sets,
            peers,
            reference,
            title,
            horizon,
        } => {
            for p in &peers {
                bench_learning::take_peer(&out, p, &seeds)?;
            }
            if let Some(config) = config {
                if let Some(steps) = steps {
                    let cfg = common::config::Config::load(&config, &sets)?;
                    let per_epoch = cfg.train.steps_per_epoch;
                    anyhow::ensure!(
                        steps > 0 && steps % per_epoch == 0,
                        "--steps must be a positive multiple of train.steps_per_epoch ({per_epoch})"
                    );
                    sets.push(format!("train.epochs={}", steps / per_epoch));
                }
                let label = label.unwrap_or_else(|| {
                    config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into())
                });
                bench_learning::run_seeds(&config, &label, &seeds, &sets, jobs, &out)?;
            }
            println!("{}", bench_learning::write_report(&out, &title, reference.as_deref(), horizon)?.display());
        }
        Command::Act { checkpoint, obs, skill } => {
            println!("{}", serde_json::json!({ "action": act::act(&checkpoint, &obs, skill)? }));
        }
        Command::Plot { run_dirs, metrics, out, title } => plot::plot(&run_dirs, &metrics, &out, &title)?,
        Command::Rollout { env, episodes, seed, variant } => {
            let mut spec = EnvSpec::new(env);
            variant.apply(&mut spec);
            let mut env = Env::new(&spec)?;
            env.seed(seed);
            let stats = run_episodes(&mut env, &mut RandomPolicy::new(seed), episodes)?;
            for (i, e) in stats.episodes.iter().enumerate() {
                let end = if e.terminated { "terminated" } else { "time limit" };
                println!("episode {i}: return {:.2} over {} steps ({end})", e.ret, e.steps);
            }
            println!(
                "{}: {} env steps in {:.2} s = {:.0} env steps/s (random policy, seed {seed})",
                spec.kind.name(),
                stats.env_steps,
                stats.wall_s,
                stats.steps_per_s()
            );
        }
        Command::Render { target, skills, episodes, steps, size, gif_every, tile_frames, seed, out } => {
            let spec = render::RenderSpec {
                skills,
                episodes,
                steps,
                width: size.0,
                height: size.1,
                gif_every: gif_every as u32,
                tile_frames,
                seed,
                ..Default::default()
            };
            let drawn = render::render(&target, &spec, &out)?;
            println!("{}: {} GIFs and {}", out.display(), drawn.gifs.len(), drawn.sheet.display());
        }
        Command::Replay { target, episode, actor, env_index, out, size, gif_every, model_path } => {
            let key = replay::EpisodeKey { actor, env_index, episode };
            let clip = out.as_deref().map(|path| replay::Clip {
                path,
                width: size.0,
                height: size.1,
                every: gif_every as u32,
            });
            let r = replay::replay(&target, key, clip, model_path.as_deref())?;
            let which = format!("episode {episode} of actor {actor} env {env_index}");
            if let Some(m) = r.mismatch {
                anyhow::bail!("{}: {which} is not reproduced: at step {}, {}", target.display(), m.step, m.what);
            }
            println!(
                "{}: {which}: {} steps re-simulated from its reset state; every observation, env reward and the \
                 end flag reproduced exactly",
                target.display(),
                r.steps
            );
            if let Some(path) = out {
                println!("drawn to {}", path.display());
            }
        }
        Command::EnvReplay { file, variant } => {
            env_replay::run(&file, |spec| variant.apply(spec), &mut std::io::stdout().lock())?;
        }
        Command::BenchResume { config, transitions, scratch } => {
            let cfg = common::config::Config::load(&config, &[])?;
            let c = bench_resume::bench(&cfg, transitions, &scratch)?;
            let mb = |b: u64| b as f64 / 1e6;
            println!(
                "{} transitions: MCAP {:.1} MB written in {:.2} s ({:.0}/s); replay rebuilt in {:.2} s ({:.0}/s)",
                c.transitions,
                mb(c.mcap_bytes),
                c.log_s,
                c.transitions as f64 / c.log_s,
                c.rebuild_s,
                c.transitions as f64 / c.rebuild_s
            );
            println!(
                "checkpoint: {:.2} MB, written in {:.3} s (with fsync), read and restored in {:.3} s",
                mb(c.checkpoint_bytes),
                c.checkpoint_write_s,
                c.checkpoint_restore_s
            );
        }
        Command::BenchEnv { steps, rounds } => {
            anyhow::ensure!(steps > 0 && rounds > 0, "--steps and --rounds must be positive");
            for kind in EnvKind::ALL {
                let row = bench_env::bench(kind, steps, rounds)?;
                println!(
                    "{}: env steps/s={:.0}  raw mj_step x5 steps/s={:.0}  wrapper overhead={:.1}%",
                    row.env,
                    row.wrapper_steps_per_s,
                    row.raw_steps_per_s,
                    row.overhead_pct()
                );
            }
        }
        Command::BenchTransport { seconds } => {
            let weights = learner::bench::diayn_config(1, 1);
            let policy = weights.policy_shape();
            let r = bench_transport::bench_transport(seconds, policy.num_params())?;
            println!(
                "transitions_per_s={:.0} latency_p50_us={:.1} latency_p99_us={:.1} broadcast_{}_floats_ms={:.3}",
                r.transitions_per_s,
                r.latency_p50_us,
                r.latency_p99_us,
                policy.num_params(),
                r.broadcast_ms
            );
        }
        Command::BenchActor { steps, envs } => {
            anyhow::ensure!(envs.iter().all(|&e| e > 0), "--envs must be positive");
            let config = learner::bench::diayn_config(1, 1);
            for envs in envs {
                // Best of 3 alternating measurements each: the machine is shared and noisy.
                let (mut with, mut raw) = (0.0f64, 0.0f64);
                for _ in 0..3 {
                    let (w, r) = bench_transport::bench_actor(&config, envs, steps)?;
                    (with, raw) = (with.max(w), raw.max(r));
                }
                println!(
                    "envs_per_actor={envs} actor_steps_per_s={with:.0} raw_env_steps_per_s={raw:.0} ratio={:.2}",
                    with / raw
                );
            }
        }
        Command::BenchLearner { threads, seconds, q_nets, checkpoint: Some(path), random_data } => {
            anyhow::ensure!(threads >= 1, "--threads must be at least 1");
            let (r, data) = learner::bench::bench_checkpoint(&path, threads, !random_data, seconds)?;
            let _ = q_nets;
            println!(
                "rust threads={threads} checkpoint={} data={data} updates={} updates_per_s={:.1}",
                path.display(),
                r.updates,
                r.updates_per_s()
            );
        }
        Command::BenchLearner { threads, seconds, q_nets, checkpoint: None, .. } => {
            anyhow::ensure!(threads >= 1, "--threads must be at least 1");
            let config = learner::bench::diayn_config(threads, q_nets as usize);
            let r = learner::bench::bench_updates(&config, seconds);
            println!(
                "rust threads={threads} q_nets={q_nets} batch={} updates={} updates_per_s={:.1}",
                config.sac.batch_size,
                r.updates,
                r.updates_per_s()
            );
        }
    }
    Ok(())
}

/// `WIDTHxHEIGHT`, each 16-4096 pixels.
/// A count a user types, bounded before anything is created: MIN..=MAX.
fn count<const MIN: usize, const MAX: usize>(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (MIN..=MAX).contains(&n) => Ok(n),
        _ => Err(format!("{text:?}: expected a whole number from {MIN} to {MAX}")),
    }
}

fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{text:?}: expected WIDTHxHEIGHT, e.g. 240x180, each 16-4096");
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}
