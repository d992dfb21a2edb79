//! A run directory and its protocol: the files a run leaves (`config.toml` the resolved config, its
//! input paths relative to the directory,
//! `metrics.jsonl` one object per epoch, `checkpoint.ckpt` the latest and `checkpoint.1.ckpt`, ...
//! the ones before it, `transitions.mcap` and a resumed run's `transitions.1.mcap`, ...,
//! `summary.json` at the end, `run.lock` held while a run uses it), claiming a directory for a
//! config, the lock, how a run ended and whether a summary that says finished is believed.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::config::Config;
use common::files::write_atomic;
use serde_json::Value;

pub const CONFIG_FILE: &str = "config.toml";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";
pub const SUMMARY_FILE: &str = "summary.json";
pub const MCAP_FILE: &str = "transitions.mcap";

pub const LOCK_FILE: &str = "run.lock";

/// `dir`'s config.toml. Its input paths are recorded relative to `dir` (`config_text`), so that
/// a pipeline directory copied elsewhere names its own stages; they come back as from the
/// working directory.
pub fn read_config(dir: &Path) -> Result<Config, common::config::ConfigError> {
    Ok(Config::load(&dir.join(CONFIG_FILE), &[])?.inputs_resolved_from(dir))
}

/// What `dir`'s config.toml holds for `config`: its input paths relative to `dir`.
pub fn config_text(dir: &Path, config: &Config) -> String {
    config.inputs_relative_to(dir).to_toml()
}

/// Writes `dir`'s config.toml (`config_text`).
pub fn write_config(dir: &Path, config: &Config) -> Result<()> {
    write_atomic(&dir.join(CONFIG_FILE), config_text(dir, config).as_bytes()).context("cannot write config")
}

/// The newest checkpoint file first, then the older ones kept beside it.
pub fn checkpoint_files(dir: &Path, keep: usize) -> Vec<PathBuf> {
    (0..keep.max(1))
        .map(|k| match k {
            0 => dir.join(CHECKPOINT_FILE),
            k => dir.join(format!("checkpoint.{k}.ckpt")),
        })
        .collect()
}

/// Whether `dir` holds a checkpoint to resume from: the newest, or one of those kept before it
/// (a kill between the rotation's renames and the new write leaves only `checkpoint.1.ckpt`).
pub fn has_checkpoint(dir: &Path, keep: usize) -> bool {
    checkpoint_files(dir, keep).iter().any(|p| p.exists())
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
        let mut file = common::files::open_lock(&path)?;
        if file.try_lock().is_err() {
            let pid = common::files::read_text(&path).unwrap_or_default();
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
    // How a distributed run schedules its transitions is recorded by the run itself (its
    // checkpoint and summary: `Schedule`) and checked on resume; a single-process run has none.
    c.train.policy_lag = common::config::DEFAULT_POLICY_LAG;
    c.train.weights_every = 1;
    if let Some(settings) = c.mode.rules_mut().fine_tuning_mut() {
        settings.assignment.clear();
    }
    // An input named relative to the working directory or absolute is the same file.
    let inputs: Vec<PathBuf> = c.input_paths().iter().map(|p| common::paths::absolute(p)).collect();
    c.set_input_paths(&inputs);
    c
}

/// The first key (in sorted order) whose value differs between two configs as far as a run's
/// result depends on them (`comparable`), with both values.
pub fn first_difference(a: &Config, b: &Config) -> Option<(String, String, String)> {
    let (a, b) = (comparable(a), comparable(b));
    fn flatten(prefix: &str, v: &Value, out: &mut std::collections::BTreeMap<String, String>) {
        match v {
            Value::Object(m) => m.iter().for_each(|(k, v)| flatten(&format!("{prefix}{k}."), v, out)),
            v => {
                out.insert(prefix.trim_end_matches('.').to_string(), v.to_string());
            }
        }
    }
    let (mut fa, mut fb) = (Default::default(), Default::default());
    flatten("", &serde_json::to_value(&a).ok()?, &mut fa);
    flatten("", &serde_json::to_value(&b).ok()?, &mut fb);
    let keys: std::collections::BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    keys.into_iter().find(|k| fa.get(*k) != fb.get(*k)).map(|k| {
        let show = |m: &std::collections::BTreeMap<String, String>| m.get(k).cloned().unwrap_or_else(|| "unset".into());
        (k.clone(), show(&fa), show(&fb))
    })
}

/// Takes `dir` for a run of `config`: a new (or empty) directory is claimed and prepared; one that
/// holds a run of the same config is either finished (left alone) or continued (with this
/// command's thread count); another config's
/// run is refused with one line naming the first differing key. The lock makes this atomic: of
/// two commands on one directory, one gets it and the other is refused. A fine-tuning run's
/// skills are scored afterwards (`objective::finetune::assigned_in`).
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
    let stored = match common::files::read_text(dir.join(CONFIG_FILE)) {
        Ok(text) if !text.is_empty() => {
            Config::parse(&text, &dir.join(CONFIG_FILE).display().to_string(), &[])?.inputs_resolved_from(dir)
        }
        _ => {
            // New: only the lock (and perhaps an empty config of a claim that died) is there.
            if entries().iter().any(|n| !ours(n)) {
                bail!("{}: run directory exists and is not empty; pass a new --run-dir", dir.display());
            }
            write_config(dir, config)?;
            return Ok(Claim::Run(Box::new(config.clone()), lock));
        }
    };
    if let Some((key, there, here)) = first_difference(&stored, config) {
        bail!(
            "{}: holds a run of another config ({key} is {there} there, {here} here); pass a new --run-dir",
            dir.display()
        );
    }
    match ending(dir, Some(stored.total_transitions())) {
        Some((Status::Finished, _)) => {
            return Ok(Claim::Finished(common::files::read_text(dir.join(SUMMARY_FILE))?));
        }
        Some((_, Some(why))) => {
            common::say!("{}: summary.json says finished, but {why}; resuming from its checkpoint", dir.display());
        }
        _ => {}
    }
    // A continued run takes the thread count of the command that continues it (results do not
    // depend on it): a cut run moved to a machine with more cores uses them. The directory's
    // config says what runs now.
    let mut stored = stored;
    if stored.train.threads != config.train.threads {
        common::say!(
            "{}: continuing with {} learner thread(s) (it ran with {})",
            dir.display(),
            config.train.threads,
            stored.train.threads
        );
        stored.train.threads = config.train.threads;
        write_config(dir, &stored)?;
    }
    Ok(Claim::Run(Box::new(stored), lock))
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
    pub(crate) error: Option<String>,
    pub transitions_inserted: u64,
    pub updates: u64,
    /// Transitions known to be missing: gaps in the step numbers of an actor's episodes.
    pub(crate) dropped: u64,
    pub(crate) actor_restarts: u64,
    /// Distributed mode: learner processes the launcher restarted (it adds the count).
    pub(crate) learner_restarts: u64,
    pub(crate) wall_s: f64,
    pub(crate) final_eval_return: Option<f64>,
    /// Transitions inserted per actor id.
    pub(crate) per_actor: std::collections::BTreeMap<u32, u64>,
    /// A finished run: the checksum of each file it leaves for others (`output_crcs`), so a
    /// summary that says finished is believed only with the files it finished with.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub(crate) files: std::collections::BTreeMap<String, u32>,
    /// How `files` are checksummed (`FILES_CHECKSUM`; absent: CRC-32, an older summary).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) files_checksum: Option<String>,
    /// How the transitions were taken: actor processes, policy lag, weights_every (one actor at
    /// lag 0 and weights_every 1: lockstep, the single-process run's transitions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) schedule: Option<common::ipc::policy_lag::Schedule>,
    /// "inline" (one process) or "distributed" (actor processes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) mode: Option<String>,
}

/// How the run in `dir` ended, from its `summary.json`: none if it has none (still running,
/// killed, or never started). A summary from before `status` existed was written at the end or
/// on a stop request: finished if it inserted `target` transitions (any, when `target` is none).
/// A summary that says finished counts only if `unfinished_files` finds nothing (otherwise:
/// interrupted, to be resumed from its checkpoint).
pub fn ended(dir: &Path, target: Option<u64>) -> Option<Status> {
    ending(dir, target).map(|(status, _)| status)
}

/// `ended`, with why a summary that says finished was not believed.
fn ending(dir: &Path, target: Option<u64>) -> Option<(Status, Option<String>)> {
    let summary: Value = serde_json::from_str(&common::files::read_text(dir.join(SUMMARY_FILE)).ok()?).ok()?;
    let status = match summary.get("status") {
        Some(s) => serde_json::from_value(s.clone()).ok()?,
        None if target.is_none_or(|t| summary["transitions_inserted"].as_u64() == Some(t)) => Status::Finished,
        None => Status::Interrupted,
    };
    Some(match status {
        Status::Finished => match unfinished_files(dir, &summary) {
            Some(why) => (Status::Interrupted, Some(why)),
            None => (Status::Finished, None),
        },
        s => (s, None),
    })
}

/// The last complete line of a run's metrics.jsonl (None before its first epoch).
pub fn last_metrics(dir: &Path) -> Option<Value> {
    let text = common::files::read_text(dir.join(METRICS_FILE)).ok()?;
    text.lines().rev().find_map(|l| serde_json::from_str::<Value>(l).ok())
}

/// How a summary's `files` are checksummed: CRC-32C. Not CRC-32, which every checkpoint ends with
/// (common/src/checkpoint.rs): a file that ends with its own CRC-32 has the whole-file CRC-32 of
/// every other such file (the CRC's residue, 0x2144DF1C), so a checkpoint swapped for another
/// run's would have passed.
pub const FILES_CHECKSUM: &str = "crc32c";

/// The checksum of a file's bytes as `summary` records its `files`: by its `files_checksum`, or
/// CRC-32 for the summaries written before that existed.
pub fn file_checksum(summary: &Value, bytes: &[u8]) -> u32 {
    match summary.get("files_checksum").and_then(Value::as_str) {
        Some(FILES_CHECKSUM) => crc32c::crc32c(bytes),
        _ => crc32fast::hash(bytes),
    }
}

/// Why a run whose summary says finished is not: its metrics stop short of the env steps its
/// own config.toml asks for (a summary edited, or copied from another run), or a file it
/// finished with changed since (its checksum in the summary's `files`; summaries from before
/// `files` existed are checked by their metrics only).
fn unfinished_files(dir: &Path, summary: &Value) -> Option<String> {
    if let Ok(own) = read_config(dir) {
        let target = own.total_transitions();
        let steps = last_metrics(dir).and_then(|m| m["env_steps"].as_u64()).unwrap_or(0);
        if steps != target {
            return Some(format!("{METRICS_FILE} ends at {steps} of {target} env steps"));
        }
    }
    let files = summary.get("files").and_then(Value::as_object)?;
    for (name, crc) in files {
        // A file taken away is not a changed one (evidence directories keep only what later
        // stages read); a later stage that needs it says so when it opens it.
        match common::files::read(dir.join(name)) {
            Err(_) => {}
            Ok(bytes) if crc.as_u64() != Some(file_checksum(summary, &bytes).into()) => {
                return Some(format!("{name} is not the file it finished with (its checksum differs)"));
            }
            Ok(_) => {}
        }
    }
    None
}

/// The files a finished run leaves for later stages and reports, each with its checksum
/// (`FILES_CHECKSUM`): all but
/// the MCAP logs (large; their chunks carry CRCs), `*.log`, older checkpoints, the lock, the
/// summary, TensorBoard's event file (a view of metrics.jsonl) and hidden files.
pub(crate) fn output_crcs(dir: &Path) -> Result<std::collections::BTreeMap<String, u32>> {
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
            || name == SUMMARY_FILE
            || name.contains(common::logs::tensorboard::FILE_MARK);
        if !skip && entry.file_type()?.is_file() {
            let bytes = common::files::read(entry.path()).with_context(|| format!("{}", entry.path().display()))?;
            files.insert(name, crc32c::crc32c(&bytes));
        }
    }
    Ok(files)
}

/// A run directory with logs or metrics but no checkpoint (killed before its first one, or its
/// checkpoints deleted) starts over; what the earlier attempt wrote is moved to
/// `DIR/discarded.<k>/`, not overwritten, and a line says so.
pub(crate) fn set_aside_without_checkpoint(dir: &Path) -> Result<()> {
    let metrics = dir.join(METRICS_FILE);
    let mut earlier = common::logs::mcap_log::log_files(dir);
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
    common::say!(
        "{}: no checkpoint to resume from; starting over (the earlier files are in {})",
        dir.display(),
        aside.display()
    );
    Ok(())
}

/// `runs/<config name>-<unix seconds>`: a fresh default run directory.
pub fn default_run_dir(config_path: &Path) -> PathBuf {
    let stem = config_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from("runs").join(format!("{stem}-{secs}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run's result depends on its own mode's section, not on the sections of other modes its
    /// file gives (a pipeline's base config names its later stages' settings).
    #[test]
    fn configs_differ_only_in_what_their_mode_reads() {
        let base = "[env]\nkind = \"half_cheetah\"\n[distill]\nteacher = \"t.ckpt\"\n";
        let parse = |mode: &str, sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Config::parse(&format!("mode = \"{mode}\"\n{base}"), "t", &sets).unwrap()
        };
        let widths = ["distill.widths=[8]"];
        assert_eq!(first_difference(&parse("diayn", &[]), &parse("diayn", &widths)), None);
        let (key, a, b) = first_difference(&parse("distill", &[]), &parse("distill", &widths)).unwrap();
        assert_eq!((key.as_str(), a.as_str(), b.as_str()), ("distill.widths", "[20,300]", "[8]"));
        let (key, a, b) = first_difference(&parse("diayn", &[]), &parse("distill", &[])).unwrap();
        assert_eq!((key.as_str(), a.as_str(), b.as_str()), ("distill.depth", "unset", "2"));
    }
}
