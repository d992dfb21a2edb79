//! A run directory and the single-process run loop (`launcher run CONFIG --inline`): the actor
//! loop and the learner in one thread, one update per inserted transition. Same seed and config
//! give bit-identical metrics (all but `time/*`) and checkpoints.
//!
//! Run directory: `config.toml` (the resolved config), `metrics.jsonl` (one object per epoch),
//! `checkpoint.ckpt` (latest), `transitions.mcap` (every accepted transition, if
//! `train.log_mcap`), `summary.json` (at the end, `status` finished, or interrupted when a stop
//! was requested before the last epoch).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use actor::worker::ActorLoop;
use anyhow::{Context, Result, bail};
use common::checkpoint::write_atomic;
use common::config::{Config, Mode};
use common::mcap_log::McapLog;
use common::tasks::Task;
use common::wire::Transition;
use serde_json::{Map, Value, json};

use crate::agent::{Learner, Objective, UpdateStats, streams};
use crate::diayn::Discriminator;
use crate::eval::{EvalResult, EvalSpec, evaluate};

pub const CONFIG_FILE: &str = "config.toml";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";
pub const SUMMARY_FILE: &str = "summary.json";
pub const MCAP_FILE: &str = "transitions.mcap";

/// Creates `dir` (which must not exist or be empty) and writes the resolved config into it. The
/// directory is claimed by creating its `config.toml` exclusively, so of two runs started on one
/// directory at once exactly one gets it.
pub fn prepare_run_dir(dir: &Path, config: &Config) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("{}: exists and is not a directory; pass a new --run-dir", dir.display());
    }
    let not_empty =
        || anyhow::anyhow!("{}: run directory exists and is not empty; pass a new --run-dir", dir.display());
    if dir.exists() && std::fs::read_dir(dir).map(|mut d| d.next().is_some()).unwrap_or(true) {
        return Err(not_empty());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create run directory", dir.display()))?;
    match std::fs::OpenOptions::new().write(true).create_new(true).open(dir.join(CONFIG_FILE)) {
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(not_empty()),
        Err(e) => return Err(e).with_context(|| format!("{}: cannot write config", dir.display())),
    }
    write_atomic(&dir.join(CONFIG_FILE), config.to_toml().as_bytes())
        .with_context(|| format!("{}: cannot write config", dir.display()))
}

/// Prepares `dir` for `config` and returns the config the run uses: fine-tuning modes get their
/// skill assignment here (every skill scored, `skill_scores.json`), and the resolved config
/// replaces `config.toml`, so the learner and every actor read the same assignment.
pub fn prepare(dir: &Path, config: &Config) -> Result<Config> {
    prepare_run_dir(dir, config)?;
    let resolved = crate::skills::resolve(config, Some(dir))?;
    if resolved != *config {
        write_atomic(&dir.join(CONFIG_FILE), resolved.to_toml().as_bytes())?;
    }
    Ok(resolved)
}

/// Means of the update statistics over an epoch.
#[derive(Default)]
struct EpochStats {
    updates: u64,
    sums: [f64; 10],
    /// Mode `distill`: (loss, accuracy, agreement) sums per student.
    student_sums: Vec<[f64; 3]>,
    episode_returns: Vec<f64>,
}

const STAT_NAMES: [&str; 10] = [
    "losses/qf_loss",
    "losses/vf_loss",
    "losses/policy_loss",
    "charts/entropy",
    "charts/q_mean",
    "charts/v_mean",
    "charts/alpha",
    "losses/disc_loss",
    "charts/disc_accuracy",
    "charts/pseudo_reward",
];

impl EpochStats {
    fn add(&mut self, s: &UpdateStats) {
        let d = s.disc.unwrap_or_default();
        let vals = [
            s.sac.q_loss,
            s.sac.v_loss,
            s.sac.policy_loss,
            s.sac.entropy,
            s.sac.q_mean,
            s.sac.v_mean,
            s.sac.alpha,
            d.loss,
            d.accuracy,
            d.mean_reward,
        ];
        for (sum, v) in self.sums.iter_mut().zip(vals) {
            *sum += v as f64;
        }
        self.student_sums.resize(s.students.len(), [0.0; 3]);
        for (sum, st) in self.student_sums.iter_mut().zip(&s.students) {
            for (a, v) in sum.iter_mut().zip([st.loss, st.accuracy, st.agreement]) {
                *a += v as f64;
            }
        }
        self.updates += 1;
    }

    fn write(&self, m: &mut Map<String, Value>, mode: Mode, student_widths: &[usize]) {
        let mean = |sum: f64| if self.updates > 0 { json!(sum / self.updates as f64) } else { Value::Null };
        let names = match mode {
            Mode::Distill => &[][..],
            m if m.rewards_from_discriminator() => &STAT_NAMES[..],
            _ => &STAT_NAMES[..7],
        };
        for (name, sum) in names.iter().zip(self.sums) {
            m.insert((*name).into(), mean(sum));
        }
        for (k, w) in student_widths.iter().enumerate() {
            let sums = self.student_sums.get(k).copied().unwrap_or_default();
            for (name, sum) in ["loss", "accuracy", "agreement"].iter().zip(sums) {
                m.insert(format!("students/w{w}/{name}"), mean(sum));
            }
        }
        let ret = if self.episode_returns.is_empty() {
            Value::Null
        } else {
            json!(self.episode_returns.iter().sum::<f64>() / self.episode_returns.len() as f64)
        };
        m.insert("charts/episodic_return".into(), ret);
        m.insert("charts/episodes".into(), json!(self.episode_returns.len()));
        m.insert("charts/episode_returns".into(), json!(self.episode_returns));
    }
}

/// Deterministic validation of the current policy, with the mode's scores as `eval/*` fields;
/// `eval/return` is the headline: the pseudo-reward on the discriminator that shapes the reward
/// (diayn, retrain, curriculum; distill: the teacher's), else the task return.
fn validate(learner: &Learner, skills: &[u32], seed: u64) -> Result<Map<String, Value>> {
    let config = &learner.config;
    let fine_tuned: Vec<Task> = config
        .finetune
        .assignment
        .iter()
        .map(|a| Task::from_name(&a.task, config.env.kind))
        .collect::<Result<_, _>>()?;
    let tasks = match config.mode {
        Mode::Herf => fine_tuned,
        _ => vec![Task::from_name(&config.task, config.env.kind)?],
    };
    let mut discs: Vec<&Discriminator> = learner.objective.discriminator().into_iter().collect();
    match &learner.objective {
        Objective::Frozen(c) => discs.push(&c.original),
        Objective::Distill(d) => discs.extend(&d.students),
        _ => {}
    }
    let nets = &learner.sac.nets;
    let critic = Some(common::policy::Critic { net: &nets.q, params: &nets.q_params });
    let spec =
        EvalSpec { skills, tasks: &tasks, discs: &discs, episodes: config.train.eval_episodes, record: false, critic };
    let r = evaluate(config, &nets.policy, &nets.policy_params, &spec, seed)?;
    let mut m = Map::new();
    let headline = match config.mode {
        Mode::Herf => (0..tasks.len()).map(|k| r.task_return[k][k]).collect(),
        _ if !r.disc_return.is_empty() => r.disc_return[0].clone(),
        _ => r.task_return[0].clone(),
    };
    m.insert("eval/return".into(), json!(EvalResult::mean(&headline)));
    m.insert("eval/env_return_per_skill".into(), json!(r.env_return));
    m.insert("eval/task_return_per_skill".into(), json!(r.task_return[0]));
    if let Some(acc) = r.disc_accuracy.first() {
        m.insert("eval/disc_return_per_skill".into(), json!(r.disc_return[0]));
        m.insert("eval/disc_return_unclamped".into(), json!(EvalResult::mean(&r.disc_return_unclamped[0])));
        m.insert("eval/disc_accuracy".into(), json!(acc));
    }
    match &learner.objective {
        Objective::Frozen(c) => {
            m.insert("eval/stage".into(), json!(c.current));
            m.insert("eval/original_return".into(), json!(EvalResult::mean(&r.disc_return[1])));
            m.insert("eval/original_return_per_skill".into(), json!(r.disc_return[1]));
            m.insert("eval/original_accuracy".into(), json!(r.disc_accuracy[1]));
        }
        Objective::Distill(d) => {
            for (k, w) in d.widths().into_iter().enumerate() {
                m.insert(format!("eval/students/w{w}/return"), json!(EvalResult::mean(&r.disc_return[k + 1])));
                m.insert(format!("eval/students/w{w}/accuracy"), json!(r.disc_accuracy[k + 1]));
                m.insert(format!("eval/students/w{w}/agreement"), json!(r.disc_agreement[k + 1]));
            }
        }
        _ => {}
    }
    if config.mode == Mode::Herf {
        for (a, v) in config.finetune.assignment.iter().zip(&headline) {
            m.insert(format!("eval/herf/{}", a.task), json!(v));
        }
    }
    Ok(m)
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Every configured transition was taken.
    Finished,
    /// Stopped early on request (SIGINT/SIGTERM): checkpoint and MCAP as far as it got.
    Interrupted,
    /// Stopped by an error (`error` in the summary), e.g. a full disk.
    Failed,
}

/// What an ended run reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    pub status: Status,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    pub transitions_inserted: u64,
    pub updates: u64,
    /// Transitions known to be missing: gaps in the step numbers of an actor's episodes.
    pub dropped: u64,
    pub actor_restarts: u64,
    pub wall_s: f64,
    pub final_eval_return: Option<f64>,
    /// Transitions inserted per actor id.
    pub per_actor: std::collections::BTreeMap<u32, u64>,
}

/// How the run in `dir` ended, from its `summary.json`: none if it has none (still running,
/// killed, or never started). A summary from before `status` existed was written at the end or
/// on a stop request: finished if it inserted `target` transitions (any, when `target` is none).
pub fn ended(dir: &Path, target: Option<u64>) -> Option<Status> {
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join(SUMMARY_FILE)).ok()?).ok()?;
    match summary.get("status") {
        Some(s) => serde_json::from_value(s.clone()).ok(),
        None if target.is_none_or(|t| summary["transitions_inserted"].as_u64() == Some(t)) => Some(Status::Finished),
        None => Some(Status::Interrupted),
    }
}

/// Follows every (actor, env) episode through its transitions: returns of finished episodes, and
/// gaps in step numbers (a transition that never arrived).
#[derive(Default)]
pub struct EpisodeTracker {
    open: std::collections::HashMap<(u32, u32), (u64, u32, f64)>,
    pub dropped: u64,
    pub per_actor: std::collections::BTreeMap<u32, u64>,
}

impl EpisodeTracker {
    /// Returns the task return of the episode this transition ends, if it ends one.
    pub fn observe(&mut self, t: &Transition) -> Option<f64> {
        *self.per_actor.entry(t.actor_id).or_insert(0) += 1;
        let key = (t.actor_id, t.env_index);
        let entry = self.open.entry(key).or_insert((t.episode_id, 0, 0.0));
        if entry.0 != t.episode_id {
            *entry = (t.episode_id, 0, 0.0);
        }
        if t.step > entry.1 {
            self.dropped += (t.step - entry.1) as u64;
        }
        entry.1 = t.step + 1;
        entry.2 += t.task_reward as f64;
        let ret = entry.2;
        if t.terminated != 0 || t.truncated != 0 {
            self.open.remove(&key);
            return Some(ret);
        }
        None
    }
}

/// The learner side of a run, fed one transition at a time by either mode: inserts it, logs it,
/// takes one update once the buffer is warm, and closes epochs every `steps_per_epoch`
/// transitions (metrics, validation, checkpoint).
pub struct RunLoop {
    pub config: Config,
    pub learner: Learner,
    dir: PathBuf,
    metrics: std::fs::File,
    mcap: Option<McapLog>,
    episodes: EpisodeTracker,
    stats: EpochStats,
    skills: Vec<u32>,
    start: Instant,
    epoch_start: Instant,
    epoch_transitions: usize,
    updates_before: u64,
    final_eval: Option<f64>,
}

impl RunLoop {
    pub fn new(config: &Config, dir: &Path, log_mcap: bool) -> Result<Self> {
        let metrics_path = dir.join(METRICS_FILE);
        let metrics = std::fs::File::create(&metrics_path).with_context(|| format!("{}", metrics_path.display()))?;
        let mcap = match log_mcap {
            true => Some(
                McapLog::create(&dir.join(MCAP_FILE))
                    .with_context(|| format!("{}: cannot create MCAP log", dir.display()))?,
            ),
            false => None,
        };
        Ok(RunLoop {
            config: config.clone(),
            learner: Learner::new(config)?,
            dir: dir.to_path_buf(),
            metrics,
            mcap,
            episodes: EpisodeTracker::default(),
            stats: EpochStats::default(),
            skills: config.actor_skills(),
            start: Instant::now(),
            epoch_start: Instant::now(),
            epoch_transitions: 0,
            updates_before: 0,
            final_eval: None,
        })
    }

    /// Transitions the whole run takes.
    pub fn target(&self) -> u64 {
        self.config.total_transitions()
    }

    pub fn done(&self) -> bool {
        self.learner.counters.env_steps >= self.target()
    }

    /// The policy version actors should be acting with: the number of updates so far.
    pub fn version(&self) -> u64 {
        self.learner.counters.updates
    }

    /// Takes one transition; returns the epoch's metrics when it completes an epoch.
    pub fn accept(&mut self, t: &Transition) -> Result<Option<Map<String, Value>>> {
        self.learner.insert(t);
        if let Some(log) = &self.mcap {
            log.transition(t, self.learner.counters.updates);
        }
        if let Some(ret) = self.episodes.observe(t) {
            self.stats.episode_returns.push(ret);
        }
        if self.learner.ready() {
            let s = self.learner.update();
            self.stats.add(&s);
        }
        self.epoch_transitions += 1;
        if self.epoch_transitions < self.config.train.steps_per_epoch {
            return Ok(None);
        }
        self.end_epoch().map(Some)
    }

    fn end_epoch(&mut self) -> Result<Map<String, Value>> {
        let config = &self.config;
        let learner = &mut self.learner;
        let epoch = learner.counters.epochs as usize + 1;
        learner.counters.epochs = epoch as u64;
        let train_s = self.epoch_start.elapsed().as_secs_f64();
        let mut m = Map::new();
        m.insert("epoch".into(), json!(epoch));
        m.insert("env_steps".into(), json!(learner.counters.env_steps));
        m.insert("updates".into(), json!(learner.counters.updates));
        let widths = match &learner.objective {
            Objective::Distill(d) => d.widths(),
            _ => Vec::new(),
        };
        std::mem::take(&mut self.stats).write(&mut m, config.mode, &widths);
        let last = epoch == config.train.epochs;
        if last || epoch.is_multiple_of(config.train.eval_every) {
            let seed = config.seed ^ (streams::EVAL << 40) ^ epoch as u64;
            m.extend(validate(learner, &self.skills, seed)?);
            self.final_eval = m.get("eval/return").and_then(Value::as_f64);
        }
        let every = config.train.checkpoint_every;
        if last || (every > 0 && epoch.is_multiple_of(every)) {
            save_all(learner, &self.dir)?;
        }
        // Validation above scored the stage that shaped this epoch; the next epoch may switch.
        if let Some(stage) = learner.end_epoch() {
            m.insert("curriculum/switched_to".into(), json!(stage));
        }
        // Per actor: transitions so far (the launcher spots an actor that stopped sending).
        m.insert("actors/transitions".into(), json!(self.episodes.per_actor));
        m.insert("time/wall_s".into(), json!(self.start.elapsed().as_secs_f64()));
        m.insert("time/sps".into(), json!(self.epoch_transitions as f64 / train_s));
        m.insert("time/ups".into(), json!((learner.counters.updates - self.updates_before) as f64 / train_s));
        let line = Value::Object(m.clone()).to_string();
        let metrics_path = || self.dir.join(METRICS_FILE).display().to_string();
        writeln!(self.metrics, "{line}").and_then(|_| self.metrics.flush()).with_context(metrics_path)?;
        if let Some(log) = &mut self.mcap {
            log.check().map_err(|e| anyhow::anyhow!("{}: MCAP log: {e}", self.dir.join(MCAP_FILE).display()))?;
            log.metrics(line);
        }
        self.epoch_transitions = 0;
        self.updates_before = learner.counters.updates;
        self.epoch_start = Instant::now();
        Ok(m)
    }

    /// After `error` stopped the run: closes the MCAP log and writes summary.json with status
    /// failed, as far as the disk allows (a full disk may refuse both); returns `error`.
    pub fn fail(mut self, error: anyhow::Error) -> anyhow::Error {
        if let Some(log) = self.mcap.take() {
            let _ = log.finish();
        }
        let summary = self.summary(Status::Failed, Some(format!("{error:#}")), 0);
        if let Ok(text) = serde_json::to_string_pretty(&summary) {
            let _ = write_atomic(&self.dir.join(SUMMARY_FILE), text.as_bytes());
        }
        error
    }

    /// What the run reports as it ends with `status`.
    fn summary(&mut self, status: Status, error: Option<String>, actor_restarts: u64) -> Summary {
        Summary {
            status,
            error,
            transitions_inserted: self.learner.counters.env_steps,
            updates: self.learner.counters.updates,
            dropped: self.episodes.dropped,
            actor_restarts,
            wall_s: self.start.elapsed().as_secs_f64(),
            final_eval_return: self.final_eval,
            per_actor: std::mem::take(&mut self.episodes.per_actor),
        }
    }

    /// Final checkpoint (if the last epoch did not write one), MCAP closed, `summary.json` written.
    pub fn finish(mut self, actor_restarts: u64) -> Result<Summary> {
        let status = if self.done() { Status::Finished } else { Status::Interrupted };
        if status == Status::Interrupted {
            save_all(&self.learner, &self.dir)?;
        }
        if let Some(log) = self.mcap.take() {
            log.finish().map_err(|e| anyhow::anyhow!("{}: MCAP: {e}", self.dir.display()))?;
        }
        let summary = self.summary(status, None, actor_restarts);
        write_atomic(&self.dir.join(SUMMARY_FILE), serde_json::to_string_pretty(&summary)?.as_bytes())?;
        Ok(summary)
    }
}

/// The learner checkpoint and, in mode `distill`, each student as its own discriminator file.
fn save_all(learner: &Learner, dir: &Path) -> Result<()> {
    crate::checkpoint::save(learner, &dir.join(CHECKPOINT_FILE))?;
    if let Objective::Distill(d) = &learner.objective {
        for (w, s) in d.widths().into_iter().zip(&d.students) {
            crate::checkpoint::save_discriminator(s, &learner.config.env, &dir.join(crate::distill::student_file(w)))?;
        }
    }
    Ok(())
}

/// Runs the whole config in this thread: the actor loop steps, the run loop takes each transition.
/// Once `stop` is set the run ends at the next env step, `Status::Interrupted`.
pub fn run_inline(
    config: &Config,
    dir: &Path,
    progress: &mut dyn FnMut(&Map<String, Value>),
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Summary> {
    let mut run = RunLoop::new(config, dir, config.train.log_mcap)?;
    let mut actor = ActorLoop::new(config, 0, config.seed ^ (streams::ACTOR << 40))?;
    let mut fresh = Vec::with_capacity(actor.num_envs());
    while !run.done() && !stop.load(std::sync::atomic::Ordering::Relaxed) {
        fresh.clear();
        let version = run.version();
        if let Err(e) = actor.step(&run.learner.sac.nets.policy_params, version, |t| fresh.push(*t)) {
            return Err(run.fail(e.into()));
        }
        for t in &fresh {
            if run.done() {
                break;
            }
            match run.accept(t) {
                Ok(Some(m)) => progress(&m),
                Ok(None) => {}
                Err(e) => return Err(run.fail(e)),
            }
        }
    }
    run.finish(0)
}

/// `runs/<config name>-<unix seconds>`: a fresh default run directory.
pub fn default_run_dir(config_path: &Path) -> PathBuf {
    let stem = config_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from("runs").join(format!("{stem}-{secs}"))
}
