//! The run loop (`RunLoop`), as both drivers run it — single-process (`launcher run CONFIG
//! --inline`: the actor loop and the learner in one thread) and the learner process: one update
//! per inserted transition, epochs closed every `train.steps_per_epoch` transitions (metrics,
//! validation, checkpoint). Same seed and config give bit-identical metrics (all but `time/*`)
//! and checkpoints. The directory it runs in: `run_dir`.
//!
//! Resume: the same command on an unfinished run continues from its newest readable checkpoint —
//! learner, random streams, the epoch in progress, each actor loop's state and the transitions
//! stepped but not taken are in it; the replay buffer is rebuilt from the MCAP log; epochs logged
//! after the checkpoint are dropped and taken again. The continuation is bit-identical to an
//! uninterrupted run, in either mode (the distributed one by its schedule, `common::ipc::policy_lag`).
//! A run with no checkpoint yet starts over.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use common::config::Config;
use common::files::write_atomic;
use common::ipc::actor_state::ActorState;
use common::ipc::wire::Transition;
use common::logs::mcap_log::McapLog;
use serde_json::{Map, Value, json};

use crate::agent::Learner;
use crate::episodes::EpisodeTracker;
use crate::epoch::EpochStats;
use crate::run_dir::*;
use common::ipc::policy_lag::Schedule;

/// What a run's loop holds besides the learner, saved under `run` in every checkpoint so that a
/// resumed run continues exactly: the epoch in progress, the episodes being followed and, in the
/// single-process mode, the actor loop with the transitions it had stepped that the learner had
/// not taken yet (an epoch can end inside a batch of envs).
#[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
struct RunState {
    epoch: EpochStats,
    epoch_transitions: usize,
    updates_before: u64,
    final_eval: Option<f64>,
    episodes: EpisodeTracker,
    /// Each actor loop's state before the first of its transitions the run has not taken nor
    /// holds in `pending` (single-process: the one loop after its last step).
    #[serde(default)]
    actors: Vec<ActorState>,
    /// The one actor loop, as checkpoints before `actors` kept it.
    #[serde(default, skip_serializing)]
    actor: Option<ActorState>,
    /// Transitions stepped but not taken yet, in the order the run takes them; each a
    /// `Transition`'s bytes in hex.
    pending: Vec<String>,
    /// Which transitions the run takes in which order and with which weights they were acted
    /// (none: single-process, lockstep).
    #[serde(default)]
    schedule: Option<Schedule>,
    /// Closed epochs whose lines wait on their validation (the evaluator's), oldest first.
    #[serde(default)]
    held: Vec<Map<String, Value>>,
    /// `LogFingerprint` of every transition inserted so far, in order: binds the checkpoint to
    /// the MCAP log its replay is rebuilt from (none: a checkpoint from before it existed).
    #[serde(default)]
    log_crc: Option<u32>,
}

/// A running CRC-32 over what the replay takes of each transition (ids, step, skill, the env's
/// own sizes of obs, action and next obs, rewards, ends), in insertion order. A resumed run
/// recomputes it from its MCAP files: another run's log, or another run's checkpoint, differs.
#[derive(Clone, Copy)]
pub struct LogFingerprint {
    obs: usize,
    act: usize,
}

impl LogFingerprint {
    pub fn new(config: &Config) -> Self {
        LogFingerprint { obs: common::sim::env::obs_dim(&config.env), act: common::sim::env::act_dim(config.env.kind) }
    }

    pub fn add(&self, crc: u32, t: &Transition) -> u32 {
        let mut h = crc32fast::Hasher::new_with_initial(crc);
        for v in [t.actor_id, t.env_index, t.step, t.skill] {
            h.update(&v.to_le_bytes());
        }
        h.update(&t.episode_id.to_le_bytes());
        for v in t.obs[..self.obs].iter().chain(&t.action[..self.act]).chain(&t.next_obs[..self.obs]) {
            h.update(&v.to_le_bytes());
        }
        h.update(&t.env_reward.to_le_bytes());
        h.update(&t.task_reward.to_le_bytes());
        h.update(&[t.terminated, t.truncated]);
        h.finalize()
    }
}

/// How a run takes its transitions, in words.
fn describe(s: &Schedule, single_process: bool) -> String {
    match single_process {
        true => "the single-process mode (lockstep)".into(),
        false => {
            format!("{} actor process(es) at train.policy_lag {} with train.weights_every {}", s.actors, s.lag, s.every)
        }
    }
}

fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn from_hex(text: &str) -> Option<Vec<u8>> {
    (0..text.len()).step_by(2).map(|i| text.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok())).collect()
}

/// Where a resumed run picks up: each actor loop (none: a new run) and the transitions to take first.
pub struct Resumed {
    pub actors: Vec<ActorState>,
    pub pending: Vec<Transition>,
}

/// Inserts the first `steps` transitions of the run in `dir` (its MCAP files read as one log) into
/// `replay`, in the order the run took them: the buffer as the run had it after that many.
/// Streamed: a million transitions are ~1 GB decoded. Returns how many there were and their
/// `LogFingerprint`.
pub fn rebuild_replay(
    dir: &Path,
    replay: &mut crate::replay::ReplayBuffer,
    steps: u64,
    fingerprint: LogFingerprint,
) -> Result<(u64, u32, common::logs::mcap_log::LogSummary), common::logs::mcap_log::McapLogError> {
    let (mut taken, mut crc) = (0u64, 0u32);
    let log = common::logs::mcap_log::visit_run(dir, &mut |e| {
        if let common::logs::mcap_log::Entry::Transition(l) = e
            && taken < steps
        {
            replay.insert(&l.t);
            crc = fingerprint.add(crc, &l.t);
            taken += 1;
        }
    })?;
    Ok((taken, crc, log))
}

/// The learner side of a run, fed one transition at a time by either mode: inserts it, logs it,
/// takes one update once the buffer is warm, and closes epochs every `steps_per_epoch`
/// transitions (metrics, validation; the driver then writes the checkpoint if one is due).
pub struct RunLoop {
    config: Config,
    learner: Learner,
    dir: PathBuf,
    metrics: std::fs::File,
    mcap: Option<McapLog>,
    state: RunState,
    skills: Vec<u32>,
    start: Instant,
    /// Wall time of the incarnations before this one.
    wall_before: f64,
    epoch_start: Instant,
    checkpoint_due: bool,
    /// Time this epoch spent waiting for transitions (`time/wait_s`).
    waited: std::time::Duration,
    /// The newest checkpoint holds lines back for their validation.
    saved_with_held: bool,
    fingerprint: LogFingerprint,
    events: common::logs::tensorboard::EventWriter,
    schedule: Schedule,
    /// Fed by actor processes (else by the actor loop in this thread).
    distributed: bool,
}

impl RunLoop {
    /// A new run in `dir` taking its transitions from actor processes by `schedule` (none: the
    /// single-process mode, lockstep), or the continuation of the one there if it has a
    /// checkpoint (one that died before its first checkpoint starts over).
    pub fn open(config: &Config, dir: &Path, distributed: Option<Schedule>) -> Result<(Self, Resumed)> {
        let schedule = distributed.unwrap_or_else(|| Schedule::lockstep(config));
        let has_checkpoint = crate::run_dir::has_checkpoint(dir, config.train.keep_checkpoints);
        let (mut run, resumed) = match has_checkpoint {
            true => Self::resume(config, dir, schedule)?,
            false => (Self::new(config, dir)?, Resumed { actors: Vec::new(), pending: Vec::new() }),
        };
        (run.schedule, run.distributed) = (schedule, distributed.is_some());
        Ok((run, resumed))
    }

    fn new(config: &Config, dir: &Path) -> Result<Self> {
        set_aside_without_checkpoint(dir)?;
        common::files::remove(&dir.join(SUMMARY_FILE))?;
        let metrics_path = dir.join(METRICS_FILE);
        let metrics = common::files::create(&metrics_path)?;
        let state = RunState { log_crc: Some(0), ..RunState::default() };
        Self::with(config, dir, Learner::new(config)?, metrics, state, 0.0, &[])
    }

    fn with(
        config: &Config,
        dir: &Path,
        learner: Learner,
        metrics: std::fs::File,
        state: RunState,
        wall_before: f64,
        kept: &[Map<String, Value>],
    ) -> Result<Self> {
        // TensorBoard's view: written anew from the metrics the run keeps, then one event per epoch.
        let hparams = common::logs::tensorboard::hparams_of(&serde_json::to_value(crate::run_dir::comparable(config))?);
        let events = common::logs::tensorboard::EventWriter::rewrite(dir, kept, &hparams)
            .context("cannot write the TensorBoard event file")?;
        let mcap = match config.train.log_mcap {
            true => {
                let path = common::logs::mcap_log::log_file(dir, common::logs::mcap_log::log_files(dir).len() as u32);
                let log = McapLog::create(&path, learner.counters.env_steps, &config.env)
                    .context("cannot create MCAP log")?;
                Some(log)
            }
            false => None,
        };
        let saved_with_held = !state.held.is_empty();
        Ok(RunLoop {
            config: config.clone(),
            learner,
            dir: dir.to_path_buf(),
            metrics,
            mcap,
            state,
            skills: common::plan::Plan::new(config)?.skills,
            start: Instant::now(),
            wall_before,
            epoch_start: Instant::now(),
            checkpoint_due: false,
            waited: std::time::Duration::ZERO,
            saved_with_held,
            fingerprint: LogFingerprint::new(config),
            events,
            schedule: Schedule::lockstep(config),
            distributed: false,
        })
    }

    /// The newest checkpoint that reads (an older one, with a warning, if it is damaged), the
    /// metrics cut back to its epochs, the replay rebuilt from the MCAP log up to its count.
    fn resume(config: &Config, dir: &Path, schedule: Schedule) -> Result<(Self, Resumed)> {
        let mut errors = Vec::new();
        let mut found = None;
        for path in checkpoint_files(dir, config.train.keep_checkpoints).into_iter().filter(|p| p.exists()) {
            let loaded = common::checkpoint::Checkpoint::read(&path)
                .map_err(anyhow::Error::from)
                .and_then(|c| Ok((crate::checkpoint::restore(&c, &path, config)?, c)));
            match loaded {
                Ok((learner, c)) if c.meta.contains_key("run") => {
                    found = Some((learner, c, path));
                    break;
                }
                Ok(_) => errors.push(format!("{}: no run state (written by an older build)", path.display())),
                Err(e) => errors.push(format!("{e:#}")),
            }
            common::say!("warning: {}; trying the checkpoint before it", errors.last().expect("pushed"));
        }
        let Some((mut learner, c, path)) = found else {
            bail!("{}: cannot resume: no usable checkpoint ({})", dir.display(), errors.join("; "));
        };
        let mut state: RunState =
            serde_json::from_value(c.meta["run"].clone()).with_context(|| format!("{}: run state", path.display()))?;
        if let common::mode::ObjectiveKind::Distill(settings) = config.mode.rules().objective() {
            state.epoch.name_students(&settings.widths);
        }
        if let Some(actor) = state.actor.take()
            && state.actors.is_empty()
        {
            state.actors.push(actor);
        }
        // The transitions still to come are fixed by the schedule the run began with: a resume
        // takes them by the same one (any two that give the single-process run's are one).
        let written_with = state.schedule.unwrap_or_else(|| Schedule::lockstep(config));
        let same = written_with == schedule || (written_with.is_lockstep() && schedule.is_lockstep());
        if same && !state.actors.is_empty() && state.actors.len() as u64 != schedule.actors {
            bail!(
                "{}: run state: holds {} actor loop(s) for a run of {} actor process(es) (a damaged file?)",
                path.display(),
                state.actors.len(),
                schedule.actors
            );
        }
        if !same {
            bail!(
                "{}: written by a run of {}; resume it the same way, not with {}",
                path.display(),
                describe(&written_with, state.schedule.is_none()),
                describe(&schedule, false)
            );
        }
        // Input paths aside: a pipeline directory copied elsewhere names its inputs anew
        // (launcher/src/pipeline/stages.rs `relocate`); the MCAP fingerprint below binds the data.
        // (first_difference compares what a result depends on: `comparable`.)
        let without_inputs = |c: &Config| {
            let mut c = c.clone();
            c.set_input_paths(&vec![PathBuf::new(); c.input_paths().len()]);
            c
        };
        let written_by = crate::stored::header(&c, &path)?.config;
        if let Some((key, there, here)) = first_difference(&without_inputs(&written_by), &without_inputs(config)) {
            bail!(
                "{}: written by a run of another config ({key} is {there} there, {here} in {}); cannot resume",
                path.display(),
                dir.join(CONFIG_FILE).display()
            );
        }
        let (epochs, steps) = (learner.counters.epochs, learner.counters.env_steps);

        // Epochs logged after the checkpoint are taken again; those it holds back for their
        // validation are written once it is redone from their snapshots.
        let held_from = state.held.first().and_then(|m| m.get("epoch")?.as_u64()).unwrap_or(epochs + 1);
        for m in &state.held {
            let epoch = m.get("epoch").and_then(Value::as_u64).unwrap_or(0);
            let snapshot = crate::evaluator::snapshot_file(dir, epoch);
            let validated = epoch.is_multiple_of(config.train.eval_every as u64) || epoch == config.train.epochs as u64;
            if validated && !m.contains_key(common::metrics::EVAL_RETURN) {
                anyhow::ensure!(
                    snapshot.is_file(),
                    "{}: cannot resume: epoch {epoch}'s validation is pending and its snapshot {} is gone",
                    dir.display(),
                    snapshot.display()
                );
            }
        }
        let metrics_path = dir.join(METRICS_FILE);
        let text = common::files::read_text(&metrics_path).unwrap_or_default();
        let kept: Vec<Map<String, Value>> = text
            .lines()
            .filter_map(|l| serde_json::from_str::<Map<String, Value>>(l).ok())
            .filter(|m| m.get("epoch").and_then(Value::as_u64).is_some_and(|e| e <= epochs && e < held_from))
            .collect();
        if (kept.len() + state.held.len()) as u64 != epochs {
            bail!(
                "{}: has {} of the {epochs} epochs {} needs; cannot resume",
                metrics_path.display(),
                kept.len(),
                path.display()
            );
        }
        let lines: String = kept.iter().map(|m| format!("{}\n", Value::Object(m.clone()))).collect();
        write_atomic(&metrics_path, lines.as_bytes())?;
        let wall_before = kept.last().and_then(|m| m.get(common::metrics::WALL_S)?.as_f64()).unwrap_or(0.0);
        let metrics = common::files::append(&metrics_path)?;

        if steps > 0 {
            if !config.train.log_mcap {
                bail!(
                    "{}: cannot resume: train.log_mcap is off, so the replay buffer cannot be rebuilt",
                    dir.display()
                );
            }
            let (taken, crc, log) = rebuild_replay(dir, &mut learner.replay, steps, LogFingerprint::new(config))
                .map_err(|e| anyhow::anyhow!("cannot resume: {e}"))?;
            if taken < steps {
                bail!(
                    "{}: cannot resume: the MCAP log holds {taken} of the {steps} transitions {} needs{}",
                    dir.display(),
                    path.display(),
                    if log.damage.is_empty() { String::new() } else { format!(" ({})", log.damage.join("; ")) }
                );
            }
            if state.log_crc.is_some_and(|want| want != crc) {
                bail!(
                    "{}: cannot resume: its MCAP files' first {steps} transitions are not the ones {} was trained on (a log or a checkpoint from another run?)",
                    dir.display(),
                    path.display()
                );
            }
        }
        let pending = state
            .pending
            .iter()
            .map(|h| from_hex(h).and_then(|b| Transition::from_bytes(&b)))
            .collect::<Option<Vec<_>>>()
            .with_context(|| format!("{}: run state: a pending transition does not decode", path.display()))?;
        // Checked here, before any actor starts: a damaged state or transition is one line.
        let plan = common::plan::Plan::new(config)?;
        for (i, t) in pending.iter().enumerate() {
            t.check(&plan, schedule.actors, schedule.envs as usize)
                .map_err(|e| anyhow::anyhow!("{}: run state: pending transition {i}: {e}", path.display()))?;
        }
        for (a, s) in state.actors.iter().enumerate() {
            s.check(config, &plan.skills)
                .map_err(|e| anyhow::anyhow!("{}: run state: actor {a}'s loop: {e}", path.display()))?;
        }
        let actors = state.actors.clone();
        common::say!("resuming {} at epoch {epochs} ({steps} transitions) from {}", dir.display(), path.display());
        // How it stopped before no longer says how it ends (a SIGKILL now would leave a stale
        // "interrupted" of an earlier epoch); the run writes its summary again when it ends.
        common::files::remove(&dir.join(SUMMARY_FILE))?;
        let run = Self::with(config, dir, learner, metrics, state, wall_before, &kept)?;
        Ok((run, Resumed { actors, pending }))
    }

    /// Transitions the whole run takes.
    pub fn target(&self) -> u64 {
        self.config.total_transitions()
    }

    /// Every transition taken and every epoch's line written.
    pub fn done(&self) -> bool {
        self.transitions_done() && self.state.held.is_empty()
    }

    /// Every transition taken (validations may still be out).
    pub fn transitions_done(&self) -> bool {
        self.learner.counters.env_steps >= self.target()
    }

    /// The policy version actors should be acting with: the number of updates so far.
    pub fn version(&self) -> u64 {
        self.learner.counters.updates
    }

    /// Counts `d` as time the learner waited for transitions (the epoch's `time/wait_s`).
    pub fn waited(&mut self, d: std::time::Duration) {
        self.waited += d;
    }

    /// Transitions taken so far.
    pub fn taken(&self) -> u64 {
        self.learner.counters.env_steps
    }

    /// The policy's parameters, as actors act with them.
    pub fn policy_params(&self) -> &[f32] {
        &self.learner.sac.nets.policy_params
    }

    /// Takes one transition; returns the metrics of the epochs whose lines it wrote (the one it
    /// closed, unless its validation is still with the evaluator).
    pub fn accept(&mut self, t: &Transition) -> Result<Vec<Map<String, Value>>> {
        self.learner.insert(t);
        if let Some(crc) = self.state.log_crc {
            self.state.log_crc = Some(self.fingerprint.add(crc, t));
        }
        if let Some(log) = &self.mcap {
            log.transition(t, self.learner.counters.updates);
        }
        if let Some(ret) = self.state.episodes.observe(t) {
            self.state.epoch.episode_returns.push(ret);
        }
        if self.learner.ready() {
            let s = self.learner.update();
            self.state.epoch.add(&s);
        }
        self.state.epoch_transitions += 1;
        if self.state.epoch_transitions < self.config.train.steps_per_epoch {
            return Ok(Vec::new());
        }
        self.end_epoch()
    }

    fn validated(&self, epoch: u64) -> bool {
        epoch == self.config.train.epochs as u64 || epoch.is_multiple_of(self.config.train.eval_every as u64)
    }

    fn end_epoch(&mut self) -> Result<Vec<Map<String, Value>>> {
        let config = &self.config;
        let learner = &mut self.learner;
        let epoch = learner.counters.epochs as usize + 1;
        learner.counters.epochs = epoch as u64;
        let train_s = self.epoch_start.elapsed().as_secs_f64();
        let mut m = Map::new();
        m.insert("epoch".into(), json!(epoch));
        m.insert("env_steps".into(), json!(learner.counters.env_steps));
        m.insert("updates".into(), json!(learner.counters.updates));
        std::mem::take(&mut self.state.epoch).write(&mut m);
        let last = epoch == config.train.epochs;
        if last || epoch.is_multiple_of(config.train.eval_every) {
            if self.distributed {
                // The evaluator process validates this snapshot while the learner trains on.
                // As during the epoch: a learner restored from a checkpoint takes its curriculum
                // stage from the epochs done, and this epoch was shaped by the stage before the
                // switch that may follow it (which the single-process run validates).
                learner.counters.epochs -= 1;
                let eval_dir = crate::evaluator::eval_dir(&self.dir);
                let snapshot = crate::checkpoint::to_checkpoint(learner, &eval_dir);
                learner.counters.epochs += 1;
                let path = crate::evaluator::snapshot_file(&self.dir, epoch as u64);
                common::files::create_dir(&eval_dir)
                    .and_then(|_| snapshot.write(&path))
                    .context("cannot write the validation snapshot")?;
            } else {
                let seed = common::seeds::validation(config.seed, epoch as u64);
                let started = Instant::now();
                m.extend(learner.validate(&self.skills, seed)?);
                m.insert(common::metrics::EVAL_S.into(), json!(started.elapsed().as_secs_f64()));
            }
        }
        let every = config.train.checkpoint_every;
        self.checkpoint_due = last || (every > 0 && epoch.is_multiple_of(every));
        // Validation above scored the stage that shaped this epoch; the next epoch may switch.
        if let Some(stage) = learner.end_epoch() {
            m.insert(common::metrics::CURRICULUM_SWITCHED_TO.into(), json!(stage));
        }
        // Per actor: transitions so far (the launcher spots an actor that stopped sending).
        m.insert(common::metrics::ACTORS_TRANSITIONS.into(), json!(self.state.episodes.per_actor));
        m.insert(common::metrics::WALL_S.into(), json!(self.wall_before + self.start.elapsed().as_secs_f64()));
        m.insert(common::metrics::SPS.into(), json!(self.state.epoch_transitions as f64 / train_s));
        let updates = learner.counters.updates - self.state.updates_before;
        m.insert(common::metrics::UPS.into(), json!(updates as f64 / train_s));
        m.insert(common::metrics::WAIT_S.into(), json!(std::mem::take(&mut self.waited).as_secs_f64()));
        self.state.epoch_transitions = 0;
        self.state.updates_before = learner.counters.updates;
        self.epoch_start = Instant::now();
        self.state.held.push(m);
        self.release()
    }

    /// Writes the lines of the closed epochs whose validation is in, in epoch order, and returns
    /// their metrics. A validation still out (with the evaluator, or held in a checkpoint that a
    /// single-process run resumed) keeps its line and every later one back.
    pub fn release(&mut self) -> Result<Vec<Map<String, Value>>> {
        let mut out = Vec::new();
        while let Some(m) = self.state.held.first() {
            let epoch = m.get("epoch").and_then(Value::as_u64).unwrap_or(0);
            if self.validated(epoch) && !m.contains_key(common::metrics::EVAL_RETURN) {
                let result = match self.distributed {
                    true => match common::files::read_text(crate::evaluator::result_file(&self.dir, epoch)) {
                        Ok(text) => serde_json::from_str::<Map<String, Value>>(&text)
                            .with_context(|| format!("{}: epoch {epoch}'s validation", self.dir.display()))?,
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => break,
                        Err(e) => return Err(anyhow::Error::from(e).context("the evaluator's result")),
                    },
                    false => crate::evaluator::validate_snapshot(&self.config, &self.dir, epoch)?,
                };
                self.state.held[0].extend(result);
            }
            let m = self.state.held.remove(0);
            self.write_line(&m)?;
            out.push(m);
        }
        Ok(out)
    }

    /// Whether every closed epoch's line is written.
    pub fn all_released(&self) -> bool {
        self.state.held.is_empty()
    }

    /// An epoch's line: metrics.jsonl, TensorBoard, MCAP. Written before the checkpoint that
    /// follows it: a run killed between the two takes the epoch again from the checkpoint before
    /// (and drops the line).
    fn write_line(&mut self, m: &Map<String, Value>) -> Result<()> {
        if let Some(r) = m.get(common::metrics::EVAL_RETURN).and_then(Value::as_f64) {
            self.state.final_eval = Some(r);
        }
        let line = Value::Object(m.clone()).to_string();
        let metrics_path = || self.dir.join(METRICS_FILE).display().to_string();
        writeln!(self.metrics, "{line}").and_then(|_| self.metrics.flush()).with_context(metrics_path)?;
        let events_path = self.events.path().display().to_string();
        self.events.epoch(m).with_context(|| events_path)?;
        if let Some(log) = &mut self.mcap {
            log.check().map_err(|e| anyhow::anyhow!("{}: MCAP log: {e}", self.dir.display()))?;
            log.metrics(line);
        }
        Ok(())
    }

    /// Whether the epoch just closed wants a checkpoint (`save`).
    pub fn checkpoint_due(&self) -> bool {
        self.checkpoint_due
    }

    /// Writes the checkpoint with the loop's state, each actor loop's state and the transitions
    /// stepped but not taken yet (`actors` continue after them), after the MCAP log has
    /// everything before it; the older checkpoints move down one place, the oldest of
    /// `train.keep_checkpoints` goes.
    pub fn save(&mut self, actors: Vec<ActorState>, pending: &[Transition]) -> Result<()> {
        self.checkpoint_due = false;
        if let Some(log) = &mut self.mcap {
            log.sync().map_err(|e| anyhow::anyhow!("{}: MCAP log: {e}", self.dir.display()))?;
        }
        let mut state = self.state.clone();
        state.actors = actors;
        // Snapshots of the epochs released: no checkpoint from now on needs them.
        let held: Vec<u64> = state.held.iter().filter_map(|m| m.get("epoch")?.as_u64()).collect();
        state.schedule = self.distributed.then_some(self.schedule);
        state.pending = pending.iter().map(|t| to_hex(t.as_bytes())).collect();
        let mut c = crate::checkpoint::to_checkpoint(&self.learner, &self.dir);
        c.meta.insert("run".into(), serde_json::to_value(&state)?);
        let files = checkpoint_files(&self.dir, self.config.train.keep_checkpoints);
        for k in (1..files.len()).rev() {
            if files[k - 1].exists() {
                common::files::rename(&files[k - 1], &files[k]).context("cannot keep the checkpoint before")?;
            }
        }
        c.write(&files[0]).context("cannot write checkpoint")?;
        self.saved_with_held = !held.is_empty();
        self.forget_snapshots(&held);
        self.learner.objective.save_files(&self.dir, &self.learner.config.env)
    }

    /// Removes the validation snapshots and results of every epoch not in `keep` (the run's
    /// checkpoints before the newest may still name one: a resume from them validates inline's way,
    /// from the snapshot if it is there, else refuses in one line).
    fn forget_snapshots(&self, keep: &[u64]) {
        for epoch in crate::evaluator::snapshots(&self.dir) {
            if !keep.contains(&epoch) {
                let _ = std::fs::remove_file(crate::evaluator::snapshot_file(&self.dir, epoch));
                let _ = std::fs::remove_file(crate::evaluator::result_file(&self.dir, epoch));
            }
        }
        if keep.is_empty() {
            let _ = std::fs::remove_dir(crate::evaluator::eval_dir(&self.dir));
        }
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
            dropped: self.state.episodes.dropped,
            actor_restarts,
            learner_restarts: 0,
            wall_s: self.wall_before + self.start.elapsed().as_secs_f64(),
            final_eval_return: self.state.final_eval,
            per_actor: self.state.episodes.per_actor.clone(),
            files: Default::default(),
            files_checksum: None,
            mode: Some(if self.distributed { "distributed" } else { "inline" }.into()),
            schedule: Some(self.schedule),
        }
    }

    /// Final checkpoint if the run stopped early (with the actor loops' states and the
    /// transitions not taken; none: keep the checkpoint before, as when they could not be had),
    /// MCAP closed, `summary.json` written.
    pub fn finish(
        mut self,
        actors: Option<(Vec<ActorState>, Vec<Transition>)>,
        actor_restarts: u64,
    ) -> Result<Summary> {
        let status = if self.done() { Status::Finished } else { Status::Interrupted };
        match actors {
            Some((actors, pending)) if status == Status::Interrupted || self.checkpoint_due => {
                self.save(actors, &pending)?
            }
            // The last checkpoint held lines back for validations now written: the final one
            // holds none (and no snapshot is left).
            actors if status == Status::Finished && self.saved_with_held => {
                self.save(actors.map(|(a, _)| a).unwrap_or_default(), &[])?
            }
            _ => {}
        }
        if let Some(log) = self.mcap.take() {
            log.finish().map_err(|e| anyhow::anyhow!("{}: MCAP: {e}", self.dir.display()))?;
        }
        let mut summary = self.summary(status, None, actor_restarts);
        if status == Status::Finished {
            summary.files = output_crcs(&self.dir)?;
            summary.files_checksum = Some(crate::run_dir::FILES_CHECKSUM.into());
        }
        write_atomic(&self.dir.join(SUMMARY_FILE), serde_json::to_string_pretty(&summary)?.as_bytes())?;
        Ok(summary)
    }
}
