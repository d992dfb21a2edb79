//! A run directory and the single-process run loop (`launcher run CONFIG --inline`): the actor
//! loop and the learner in one thread, one update per inserted transition. Same seed and config
//! give bit-identical metrics (all but `time/*`) and checkpoints.
//!
//! Run directory: `config.toml` (the resolved config), `metrics.jsonl` (one object per epoch),
//! `checkpoint.ckpt` (latest; `checkpoint.1.ckpt`, ... the ones before it, `train.keep_checkpoints`
//! in all), `transitions.mcap` (every accepted transition, if `train.log_mcap`; a resumed run adds
//! `transitions.1.mcap`, ...), `summary.json` (at the end: `status` finished, interrupted when a
//! stop was requested before the last epoch, or failed), `run.lock` (held while a run uses it).
//!
//! Resume: the same command on an unfinished run continues from its newest readable checkpoint —
//! learner, random streams, the epoch in progress and (single-process) the actor loop's episodes
//! are in it; the replay buffer is rebuilt from the MCAP log; epochs logged after the checkpoint
//! are dropped and taken again. Single-process, the continuation is bit-identical to an
//! uninterrupted run. With actor processes the actors start new episodes (the ones in progress
//! are abandoned, their transitions stay in the replay). A run with no checkpoint yet starts over.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use common::actor_state::ActorState;
use common::checkpoint::write_atomic;
use common::config::Config;
use common::mcap_log::McapLog;
use common::wire::Transition;
use serde_json::{Map, Value, json};

use crate::agent::{Learner, UpdateStats};
use crate::eval::{EvalResult, EvalSpec, evaluate};
use crate::objective::EpochFields;

pub const CONFIG_FILE: &str = "config.toml";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";
pub const SUMMARY_FILE: &str = "summary.json";
pub const MCAP_FILE: &str = "transitions.mcap";

pub const LOCK_FILE: &str = "run.lock";

/// The newest checkpoint file first, then the older ones kept beside it.
pub fn checkpoint_files(dir: &Path, keep: usize) -> Vec<PathBuf> {
    (0..keep.max(1))
        .map(|k| match k {
            0 => dir.join(CHECKPOINT_FILE),
            k => dir.join(format!("checkpoint.{k}.ckpt")),
        })
        .collect()
}

/// Held while a run uses its directory (an exclusive `flock` on `run.lock`, released when the
/// process dies, however it dies); a second command on the directory is refused.
pub struct RunLock(std::fs::File);

impl RunLock {
    pub fn acquire(dir: &Path) -> Result<RunLock> {
        Self::acquire_file(dir, LOCK_FILE, "another run")
    }

    /// The same lock on another file of `dir`; `holder` names who holds it in the refusal.
    pub fn acquire_file(dir: &Path, file: &str, holder: &str) -> Result<RunLock> {
        let path = dir.join(file);
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        if file.try_lock().is_err() {
            let pid = std::fs::read_to_string(&path).unwrap_or_default();
            bail!("{}: {holder} is using this directory (pid {})", dir.display(), pid.trim());
        }
        use std::io::Seek;
        let _ = file.set_len(0).and_then(|_| file.rewind()).and_then(|_| write!(file, "{}", std::process::id()));
        Ok(RunLock(file))
    }

    /// The lock's descriptor, for a child (the learner process) that keeps it held.
    pub fn fd(&self) -> i32 {
        use std::os::fd::AsRawFd;
        self.0.as_raw_fd()
    }
}

/// The pid holding `dir`'s run lock, if a live process holds it, read from the kernel's table of
/// locks (`/proc/locks`) without taking the lock: asking never turns a starting run away.
pub fn lock_holder(dir: &Path) -> Option<u32> {
    use std::os::unix::fs::MetadataExt;
    let meta = std::fs::metadata(dir.join(LOCK_FILE)).ok()?;
    let dev = meta.dev();
    // Linux's encoding of a device number (glibc's gnu_dev_major / gnu_dev_minor).
    let (major, minor) = (((dev >> 8) & 0xfff) | ((dev >> 32) & !0xfff), (dev & 0xff) | ((dev >> 12) & !0xff));
    let id = format!("{major:02x}:{minor:02x}:{}", meta.ino());
    let table = std::fs::read_to_string("/proc/locks").ok()?;
    table.lines().find_map(|line| {
        // "1: FLOCK  ADVISORY  WRITE 4242 fe:00:10135773 0 EOF"; waiters ("1: -> FLOCK …") hold nothing.
        let f: Vec<&str> = line.split_whitespace().collect();
        (f.get(1) == Some(&"FLOCK") && f.get(5) == Some(&id.as_str())).then(|| f.get(4)?.parse().ok()).flatten()
    })
}

/// What `claim` found in a run directory.
pub enum Claim {
    /// A new run, or an unfinished one to resume (`RunLoop::open` tells which): its config.
    Run(Box<Config>, RunLock),
    /// The run there has finished: its summary.json.
    Finished(String),
}

/// What must match for a run directory to be continued or reused: not the thread count (results
/// do not depend on it) nor the skill assignment a fine-tuning run fills in itself.
pub fn comparable(config: &Config) -> Config {
    let mut c = config.clone();
    c.train.threads = 1;
    c.finetune.assignment.clear();
    c
}

/// The first key (in sorted order) whose value differs between two configs, with both values.
pub fn first_difference(a: &Config, b: &Config) -> Option<(String, String, String)> {
    fn flatten(prefix: &str, v: &Value, out: &mut std::collections::BTreeMap<String, String>) {
        match v {
            Value::Object(m) => m.iter().for_each(|(k, v)| flatten(&format!("{prefix}{k}."), v, out)),
            v => {
                out.insert(prefix.trim_end_matches('.').to_string(), v.to_string());
            }
        }
    }
    let (mut fa, mut fb) = (Default::default(), Default::default());
    flatten("", &serde_json::to_value(a).ok()?, &mut fa);
    flatten("", &serde_json::to_value(b).ok()?, &mut fb);
    let keys: std::collections::BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    keys.into_iter().find(|k| fa.get(*k) != fb.get(*k)).map(|k| {
        let show = |m: &std::collections::BTreeMap<String, String>| m.get(k).cloned().unwrap_or_else(|| "unset".into());
        (k.clone(), show(&fa), show(&fb))
    })
}

/// Takes `dir` for a run of `config`: a new (or empty) directory is claimed and prepared; one that
/// holds a run of the same config is either finished (left alone) or continued; another config's
/// run is refused with one line naming the first differing key. The lock makes this atomic: of
/// two commands on one directory, one gets it and the other is refused.
pub fn claim(dir: &Path, config: &Config) -> Result<Claim> {
    if dir.exists() && !dir.is_dir() {
        bail!("{}: exists and is not a directory; pass a new --run-dir", dir.display());
    }
    let entries = || -> Vec<std::ffi::OsString> {
        std::fs::read_dir(dir).map(|d| d.filter_map(|e| e.ok()).map(|e| e.file_name()).collect()).unwrap_or_default()
    };
    // Not a run directory: files, but neither a config nor a lock (another claim may be writing
    // its config right now; the lock decides).
    // A Slurm job's log (`slurm-<id>.log`) is written there before the job's launcher starts.
    let ours = |n: &std::ffi::OsString| {
        let n = n.to_string_lossy();
        n == CONFIG_FILE || n == LOCK_FILE || n.starts_with('.') || n.starts_with("slurm-") && n.ends_with(".log")
    };
    let foreign = entries().iter().any(|n| !ours(n));
    if dir.exists() && foreign && !dir.join(CONFIG_FILE).exists() && !dir.join(LOCK_FILE).exists() {
        bail!("{}: run directory exists and is not empty; pass a new --run-dir", dir.display());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create run directory", dir.display()))?;
    let lock = RunLock::acquire(dir)?;
    let stored = match std::fs::read_to_string(dir.join(CONFIG_FILE)) {
        Ok(text) if !text.is_empty() => Config::parse(&text, &dir.join(CONFIG_FILE).display().to_string(), &[])?,
        _ => {
            // New: only the lock (and perhaps an empty config of a claim that died) is there.
            if entries().iter().any(|n| !ours(n)) {
                bail!("{}: run directory exists and is not empty; pass a new --run-dir", dir.display());
            }
            write_atomic(&dir.join(CONFIG_FILE), config.to_toml().as_bytes())
                .with_context(|| format!("{}: cannot write config", dir.display()))?;
            let resolved = crate::objective::finetune::resolve(config, Some(dir))?;
            if resolved != *config {
                write_atomic(&dir.join(CONFIG_FILE), resolved.to_toml().as_bytes())?;
            }
            return Ok(Claim::Run(Box::new(resolved), lock));
        }
    };
    if let Some((key, there, here)) = first_difference(&comparable(&stored), &comparable(config)) {
        bail!(
            "{}: holds a run of another config ({key} is {there} there, {here} here); pass a new --run-dir",
            dir.display()
        );
    }
    if ended(dir, Some(stored.total_transitions())) == Some(Status::Finished) {
        return Ok(Claim::Finished(std::fs::read_to_string(dir.join(SUMMARY_FILE))?));
    }
    if let Ok(summary) =
        serde_json::from_str::<Value>(&std::fs::read_to_string(dir.join(SUMMARY_FILE)).unwrap_or_default())
        && summary["status"] == "finished"
        && let Some(why) = unfinished_files(dir, &summary)
    {
        eprintln!("{}: summary.json says finished, but {why}; resuming from its checkpoint", dir.display());
    }
    // A fine-tuning claim that died while scoring its skills left them unassigned.
    if stored.mode.fine_tunes() && stored.finetune.assignment.is_empty() {
        let resolved = crate::objective::finetune::resolve(&stored, Some(dir))?;
        write_atomic(&dir.join(CONFIG_FILE), resolved.to_toml().as_bytes())?;
        return Ok(Claim::Run(Box::new(resolved), lock));
    }
    Ok(Claim::Run(Box::new(stored), lock))
}

/// Sums of the update statistics over an epoch, one field per metric.
#[derive(Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct Sums {
    q_loss: f64,
    v_loss: f64,
    policy_loss: f64,
    entropy: f64,
    q_mean: f64,
    v_mean: f64,
    alpha: f64,
    disc_loss: f64,
    disc_accuracy: f64,
    pseudo_reward: f64,
}

impl Sums {
    fn add(&mut self, s: &UpdateStats) {
        let d = s.disc.unwrap_or_default();
        self.q_loss += s.sac.q_loss as f64;
        self.v_loss += s.sac.v_loss as f64;
        self.policy_loss += s.sac.policy_loss as f64;
        self.entropy += s.sac.entropy as f64;
        self.q_mean += s.sac.q_mean as f64;
        self.v_mean += s.sac.v_mean as f64;
        self.alpha += s.sac.alpha as f64;
        self.disc_loss += d.loss as f64;
        self.disc_accuracy += d.accuracy as f64;
        self.pseudo_reward += d.mean_reward as f64;
    }

    /// (metric, sum) of SAC's statistics, then (with `disc`) the discriminator's.
    fn named(&self, disc: bool) -> Vec<(&'static str, f64)> {
        use common::metrics::*;
        let mut out = vec![
            (QF_LOSS, self.q_loss),
            (VF_LOSS, self.v_loss),
            (POLICY_LOSS, self.policy_loss),
            (ENTROPY, self.entropy),
            (Q_MEAN, self.q_mean),
            (V_MEAN, self.v_mean),
            (ALPHA, self.alpha),
        ];
        if disc {
            out.extend([
                (DISC_LOSS, self.disc_loss),
                (DISC_ACCURACY, self.disc_accuracy),
                (PSEUDO_REWARD, self.pseudo_reward),
            ]);
        }
        out
    }
}

/// A distilled student's sums over an epoch.
#[derive(Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct StudentSums {
    loss: f64,
    accuracy: f64,
    agreement: f64,
}

/// Means of the update statistics over an epoch.
#[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
struct EpochStats {
    updates: u64,
    sums: Sums,
    /// Mode `distill`: one per student.
    student_sums: Vec<StudentSums>,
    episode_returns: Vec<f64>,
}

impl EpochStats {
    fn add(&mut self, s: &UpdateStats) {
        self.sums.add(s);
        self.student_sums.resize(s.students.len(), StudentSums::default());
        for (sum, st) in self.student_sums.iter_mut().zip(&s.students) {
            sum.loss += st.loss as f64;
            sum.accuracy += st.accuracy as f64;
            sum.agreement += st.agreement as f64;
        }
        self.updates += 1;
    }

    fn write(&self, m: &mut Map<String, Value>, fields: &EpochFields) {
        let mean = |sum: f64| if self.updates > 0 { json!(sum / self.updates as f64) } else { Value::Null };
        if fields.sac {
            for (name, sum) in self.sums.named(fields.discriminator) {
                m.insert(name.into(), mean(sum));
            }
        }
        for (k, w) in fields.students.iter().enumerate() {
            let sums = self.student_sums.get(k).copied().unwrap_or_default();
            for (name, sum) in [("loss", sums.loss), ("accuracy", sums.accuracy), ("agreement", sums.agreement)] {
                m.insert(common::metrics::student(w, name), mean(sum));
            }
        }
        let ret = if self.episode_returns.is_empty() {
            Value::Null
        } else {
            json!(self.episode_returns.iter().sum::<f64>() / self.episode_returns.len() as f64)
        };
        m.insert(common::metrics::EPISODIC_RETURN.into(), ret);
        m.insert(common::metrics::EPISODES.into(), json!(self.episode_returns.len()));
        m.insert(common::metrics::EPISODE_RETURNS.into(), json!(self.episode_returns));
    }
}

/// Deterministic validation of the current policy, with the mode's scores as `eval/*` fields;
/// `eval/return` is the headline: the pseudo-reward on the discriminator that shapes the reward
/// (diayn, retrain, curriculum; distill: the teacher's), else the task return.
pub(crate) fn validate(learner: &Learner, skills: &[u32], seed: u64) -> Result<Map<String, Value>> {
    let config = &learner.config;
    let objective = &learner.objective;
    let tasks = objective.validation_tasks(config)?;
    let discs = objective.discriminators();
    let nets = &learner.sac.nets;
    let critic = Some(common::policy::Critic { net: &nets.q, params: &nets.q_params });
    let spec =
        EvalSpec { skills, tasks: &tasks, discs: &discs, episodes: config.train.eval_episodes, record: false, critic };
    let r = evaluate(config, &nets.policy, &nets.policy_params, &spec, seed)?;
    let mut m = Map::new();
    let headline = objective.headline(&r);
    m.insert(common::metrics::EVAL_RETURN.into(), json!(EvalResult::mean(&headline)));
    m.insert(common::metrics::EVAL_ENV_RETURN_PER_SKILL.into(), json!(r.env_return));
    m.insert(common::metrics::EVAL_TASK_RETURN_PER_SKILL.into(), json!(r.task_return[0]));
    if let Some(acc) = r.disc_accuracy.first() {
        m.insert(common::metrics::EVAL_DISC_RETURN_PER_SKILL.into(), json!(r.disc_return[0]));
        m.insert(
            common::metrics::EVAL_DISC_RETURN_UNCLAMPED.into(),
            json!(EvalResult::mean(&r.disc_return_unclamped[0])),
        );
        m.insert(common::metrics::EVAL_DISC_ACCURACY.into(), json!(acc));
    }
    objective.validation_metrics(&r, &mut m);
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
    /// Distributed mode: learner processes the launcher restarted (it adds the count).
    pub learner_restarts: u64,
    pub wall_s: f64,
    pub final_eval_return: Option<f64>,
    /// Transitions inserted per actor id.
    pub per_actor: std::collections::BTreeMap<u32, u64>,
    /// A finished run: the CRC-32 of each file it leaves for others (`output_crcs`), so a
    /// summary that says finished is believed only with the files it finished with.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub files: std::collections::BTreeMap<String, u32>,
}

/// How the run in `dir` ended, from its `summary.json`: none if it has none (still running,
/// killed, or never started). A summary from before `status` existed was written at the end or
/// on a stop request: finished if it inserted `target` transitions (any, when `target` is none).
/// A summary that says finished counts only if `unfinished_files` finds nothing (otherwise:
/// interrupted, to be resumed from its checkpoint).
pub fn ended(dir: &Path, target: Option<u64>) -> Option<Status> {
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join(SUMMARY_FILE)).ok()?).ok()?;
    let status = match summary.get("status") {
        Some(s) => serde_json::from_value(s.clone()).ok()?,
        None if target.is_none_or(|t| summary["transitions_inserted"].as_u64() == Some(t)) => Status::Finished,
        None => Status::Interrupted,
    };
    match status {
        Status::Finished if unfinished_files(dir, &summary).is_some() => Some(Status::Interrupted),
        s => Some(s),
    }
}

/// Why a run whose summary says finished is not: its metrics stop short of the env steps its
/// own config.toml asks for (a summary edited, or copied from another run), or a file it
/// finished with is missing or changed since (its CRC-32 in the summary's `files`; summaries
/// from before `files` existed are checked by their metrics only).
pub fn unfinished_files(dir: &Path, summary: &Value) -> Option<String> {
    if let Ok(own) = Config::load(&dir.join(CONFIG_FILE), &[]) {
        let target = own.total_transitions();
        let text = std::fs::read_to_string(dir.join(METRICS_FILE)).unwrap_or_default();
        let last = text.lines().rev().find_map(|l| serde_json::from_str::<Value>(l).ok());
        let steps = last.as_ref().and_then(|m| m["env_steps"].as_u64()).unwrap_or(0);
        if steps != target {
            return Some(format!("{METRICS_FILE} ends at {steps} of {target} env steps"));
        }
    }
    let files = summary.get("files").and_then(Value::as_object)?;
    for (name, crc) in files {
        match std::fs::read(dir.join(name)) {
            Err(_) => return Some(format!("{name} is missing")),
            Ok(bytes) if crc.as_u64() != Some(crc32fast::hash(&bytes).into()) => {
                return Some(format!("{name} is not the file it finished with (CRC-32 differs)"));
            }
            Ok(_) => {}
        }
    }
    None
}

/// The files a finished run leaves for later stages and reports, each with its CRC-32: all but
/// the MCAP logs (large; their chunks carry CRCs), `*.log`, older checkpoints, the lock, the
/// summary and hidden files.
fn output_crcs(dir: &Path) -> Result<std::collections::BTreeMap<String, u32>> {
    let older_checkpoint = |n: &str| {
        n.strip_prefix("checkpoint.").and_then(|r| r.strip_suffix(".ckpt")).is_some_and(|k| k.parse::<u32>().is_ok())
    };
    let mut files = std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("{}", dir.display()))? {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let skip = name.starts_with('.')
            || name.ends_with(".mcap")
            || name.ends_with(".log")
            || older_checkpoint(&name)
            || name == LOCK_FILE
            || name == SUMMARY_FILE;
        if !skip && entry.file_type()?.is_file() {
            let bytes = std::fs::read(entry.path()).with_context(|| format!("{}", entry.path().display()))?;
            files.insert(name, crc32fast::hash(&bytes));
        }
    }
    Ok(files)
}

/// Follows every (actor, env) episode through its transitions: returns of finished episodes, and
/// gaps in step numbers (a transition that never arrived).
#[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct EpisodeTracker {
    /// (actor, env) → (episode, next step, return so far); a list in checkpoints (JSON keys are strings).
    #[serde(with = "open_episodes")]
    open: std::collections::BTreeMap<(u32, u32), (u64, u32, f64)>,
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

mod open_episodes {
    use std::collections::BTreeMap;

    type Entry = ((u32, u32), (u64, u32, f64));
    type Open = BTreeMap<(u32, u32), (u64, u32, f64)>;

    pub fn serialize<S: serde::Serializer>(open: &Open, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(open.iter())
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Open, D::Error> {
        let list: Vec<Entry> = serde::Deserialize::deserialize(d)?;
        Ok(list.into_iter().collect())
    }
}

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
    actor: Option<ActorState>,
    /// Each a `Transition`'s bytes in hex.
    pending: Vec<String>,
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
        LogFingerprint { obs: common::env::obs_dim(&config.env), act: common::env::act_dim(config.env.kind) }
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

fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn from_hex(text: &str) -> Option<Vec<u8>> {
    (0..text.len()).step_by(2).map(|i| text.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok())).collect()
}

/// A run directory with logs or metrics but no checkpoint (killed before its first one, or its
/// checkpoints deleted) starts over; what the earlier attempt wrote is moved to
/// `DIR/discarded.<k>/`, not overwritten, and a line says so.
fn set_aside_without_checkpoint(dir: &Path) -> Result<()> {
    let metrics = dir.join(METRICS_FILE);
    let mut earlier = common::mcap_log::log_files(dir);
    if std::fs::metadata(&metrics).is_ok_and(|m| m.len() > 0) {
        earlier.push(metrics);
    }
    if earlier.is_empty() {
        return Ok(());
    }
    let aside = (1..).map(|k| dir.join(format!("discarded.{k}"))).find(|p| !p.exists()).expect("a free name");
    std::fs::create_dir(&aside).with_context(|| format!("{}", aside.display()))?;
    for f in earlier.iter().chain([&dir.join(SUMMARY_FILE)]).filter(|f| f.exists()) {
        let to = aside.join(f.file_name().expect("a file"));
        std::fs::rename(f, &to).with_context(|| format!("{} -> {}", f.display(), to.display()))?;
    }
    eprintln!(
        "{}: no checkpoint to resume from; starting over (the earlier files are in {})",
        dir.display(),
        aside.display()
    );
    Ok(())
}

/// Where a resumed run picks up: the actor loop (single-process) and the transitions to take first.
pub struct Resumed {
    pub actor: Option<ActorState>,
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
) -> Result<(u64, u32, common::mcap_log::LogSummary), common::mcap_log::McapLogError> {
    let (mut taken, mut crc) = (0u64, 0u32);
    let log = common::mcap_log::visit_run(dir, &mut |e| {
        if let common::mcap_log::Entry::Transition(l) = e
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
    pub config: Config,
    pub learner: Learner,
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
    fingerprint: LogFingerprint,
}

impl RunLoop {
    /// A new run in `dir`, or the continuation of the one there if it has a checkpoint (one that
    /// died before its first checkpoint starts over).
    pub fn open(config: &Config, dir: &Path) -> Result<(Self, Resumed)> {
        let has_checkpoint = checkpoint_files(dir, config.train.keep_checkpoints).iter().any(|p| p.exists());
        match has_checkpoint {
            true => Self::resume(config, dir),
            false => Ok((Self::new(config, dir)?, Resumed { actor: None, pending: Vec::new() })),
        }
    }

    fn new(config: &Config, dir: &Path) -> Result<Self> {
        set_aside_without_checkpoint(dir)?;
        let _ = std::fs::remove_file(dir.join(SUMMARY_FILE));
        let metrics_path = dir.join(METRICS_FILE);
        let metrics = std::fs::File::create(&metrics_path).with_context(|| format!("{}", metrics_path.display()))?;
        let state = RunState { log_crc: Some(0), ..RunState::default() };
        Self::with(config, dir, Learner::new(config)?, metrics, state, 0.0)
    }

    fn with(
        config: &Config,
        dir: &Path,
        learner: Learner,
        metrics: std::fs::File,
        state: RunState,
        wall_before: f64,
    ) -> Result<Self> {
        let mcap = match config.train.log_mcap {
            true => {
                let path = common::mcap_log::log_file(dir, common::mcap_log::log_files(dir).len() as u32);
                let log = McapLog::create(&path, learner.counters.env_steps, &config.env)
                    .with_context(|| format!("{}: cannot create MCAP log", path.display()))?;
                Some(log)
            }
            false => None,
        };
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
            fingerprint: LogFingerprint::new(config),
        })
    }

    /// The newest checkpoint that reads (an older one, with a warning, if it is damaged), the
    /// metrics cut back to its epochs, the replay rebuilt from the MCAP log up to its count.
    fn resume(config: &Config, dir: &Path) -> Result<(Self, Resumed)> {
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
            eprintln!("warning: {}; trying the checkpoint before it", errors.last().expect("pushed"));
        }
        let Some((mut learner, c, path)) = found else {
            bail!("{}: cannot resume: no usable checkpoint ({})", dir.display(), errors.join("; "));
        };
        let state: RunState =
            serde_json::from_value(c.meta["run"].clone()).with_context(|| format!("{}: run state", path.display()))?;
        // Input paths aside: a pipeline directory copied elsewhere names its inputs anew
        // (launcher/src/run_stages.rs `relocate`); the MCAP fingerprint below binds the data.
        let without_inputs = |c: &Config| {
            let mut c = comparable(c);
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

        // Epochs logged after the checkpoint are taken again.
        let metrics_path = dir.join(METRICS_FILE);
        let text = std::fs::read_to_string(&metrics_path).unwrap_or_default();
        let kept: Vec<Value> = text
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .filter(|m| m["epoch"].as_u64().is_some_and(|e| e <= epochs))
            .collect();
        if kept.len() as u64 != epochs {
            bail!(
                "{}: has {} of the {epochs} epochs {} needs; cannot resume",
                metrics_path.display(),
                kept.len(),
                path.display()
            );
        }
        let lines: String = kept.iter().map(|m| format!("{m}\n")).collect();
        write_atomic(&metrics_path, lines.as_bytes()).with_context(|| format!("{}", metrics_path.display()))?;
        let wall_before = kept.last().and_then(|m| m[common::metrics::WALL_S].as_f64()).unwrap_or(0.0);
        let metrics = std::fs::OpenOptions::new()
            .append(true)
            .open(&metrics_path)
            .with_context(|| format!("{}", metrics_path.display()))?;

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
        let actor = state.actor.clone();
        eprintln!("resuming {} at epoch {epochs} ({steps} transitions) from {}", dir.display(), path.display());
        let run = Self::with(config, dir, learner, metrics, state, wall_before)?;
        Ok((run, Resumed { actor, pending }))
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

    /// Actor processes start new episodes after a resume: forget the ones in progress.
    pub fn abandon_open_episodes(&mut self) {
        self.state.episodes.open.clear();
    }

    /// Takes one transition; returns the epoch's metrics when it completes an epoch.
    pub fn accept(&mut self, t: &Transition) -> Result<Option<Map<String, Value>>> {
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
        std::mem::take(&mut self.state.epoch).write(&mut m, &learner.objective.epoch_fields());
        let last = epoch == config.train.epochs;
        if last || epoch.is_multiple_of(config.train.eval_every) {
            let seed = common::seeds::validation(config.seed, epoch as u64);
            m.extend(validate(learner, &self.skills, seed)?);
            self.state.final_eval = m.get(common::metrics::EVAL_RETURN).and_then(Value::as_f64);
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
        // The epoch's line is written before its checkpoint: a run killed between the two takes
        // the epoch again from the checkpoint before (and drops the line).
        let line = Value::Object(m.clone()).to_string();
        let metrics_path = || self.dir.join(METRICS_FILE).display().to_string();
        writeln!(self.metrics, "{line}").and_then(|_| self.metrics.flush()).with_context(metrics_path)?;
        if let Some(log) = &mut self.mcap {
            log.check().map_err(|e| anyhow::anyhow!("{}: MCAP log: {e}", self.dir.display()))?;
            log.metrics(line);
        }
        self.state.epoch_transitions = 0;
        self.state.updates_before = learner.counters.updates;
        self.epoch_start = Instant::now();
        Ok(m)
    }

    /// Whether the epoch just closed wants a checkpoint (`save`).
    pub fn checkpoint_due(&self) -> bool {
        self.checkpoint_due
    }

    /// Writes the checkpoint with the loop's state (and, single-process, the actor loop's and the
    /// transitions of its last batch not taken yet), after the MCAP log has everything before it;
    /// the older checkpoints move down one place, the oldest of `train.keep_checkpoints` goes.
    pub fn save(&mut self, actor: Option<ActorState>, pending: &[Transition]) -> Result<()> {
        self.checkpoint_due = false;
        if let Some(log) = &mut self.mcap {
            log.sync().map_err(|e| anyhow::anyhow!("{}: MCAP log: {e}", self.dir.display()))?;
        }
        let mut state = self.state.clone();
        state.actor = actor;
        state.pending = pending.iter().map(|t| to_hex(t.as_bytes())).collect();
        let mut c = crate::checkpoint::to_checkpoint(&self.learner);
        c.meta.insert("run".into(), serde_json::to_value(&state)?);
        let files = checkpoint_files(&self.dir, self.config.train.keep_checkpoints);
        for k in (1..files.len()).rev() {
            if files[k - 1].exists() {
                std::fs::rename(&files[k - 1], &files[k])
                    .with_context(|| format!("{}: cannot keep the checkpoint before", files[k].display()))?;
            }
        }
        c.write(&files[0]).with_context(|| format!("{}: cannot write checkpoint", files[0].display()))?;
        self.learner.objective.save_files(&self.dir, &self.learner.config.env)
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
        }
    }

    /// Final checkpoint if the run stopped early (with the actor loop's state, single-process),
    /// MCAP closed, `summary.json` written.
    pub fn finish(mut self, actor: Option<ActorState>, actor_restarts: u64) -> Result<Summary> {
        let status = if self.done() { Status::Finished } else { Status::Interrupted };
        if status == Status::Interrupted || self.checkpoint_due {
            self.save(actor, &[])?;
        }
        if let Some(log) = self.mcap.take() {
            log.finish().map_err(|e| anyhow::anyhow!("{}: MCAP: {e}", self.dir.display()))?;
        }
        let mut summary = self.summary(status, None, actor_restarts);
        if status == Status::Finished {
            summary.files = output_crcs(&self.dir)?;
        }
        write_atomic(&self.dir.join(SUMMARY_FILE), serde_json::to_string_pretty(&summary)?.as_bytes())?;
        Ok(summary)
    }
}

/// `runs/<config name>-<unix seconds>`: a fresh default run directory.
pub fn default_run_dir(config_path: &Path) -> PathBuf {
    let stem = config_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from("runs").join(format!("{stem}-{secs}"))
}
