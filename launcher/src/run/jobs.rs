//! Independent runs of one experiment config, each a `launcher run --inline` child process, up to
//! N at once, longest first: what `launcher sweep` and `launcher bench-learning` run. A finished
//! run is reused; an unfinished one resumes from its checkpoint (or, when its config logs no MCAP
//! to rebuild the replay buffer from, is moved aside and run again). Ctrl-C/SIGTERM is passed to
//! every running child, which stops with a checkpoint; the command then exits 128 + the signal.
//! A failed run does not stop the others; the command then fails naming it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use common::config::Config;

/// One run: its directory, the `--set` overrides that make it (seed included), and a label
/// for the messages (`arm seed 3`).
#[derive(Clone, Debug)]
pub struct Job {
    pub label: String,
    pub dir: PathBuf,
    pub sets: Vec<String>,
}

/// Runs every job of `config` not finished yet, `parallel` at once; `Ok` once all are finished.
/// `what` names them in the error of a stop (`the sweep`).
pub fn run(config: &Path, jobs: &[Job], parallel: usize, what: &str) -> Result<()> {
    let exe = std::env::current_exe().context("cannot find the launcher binary")?;
    let stop = crate::stop::flag()?;
    let mut pending: Vec<(u64, &Job)> = Vec::new();
    for job in jobs {
        let c = Config::load(config, &job.sets).with_context(|| job.label.clone())?;
        let target = c.total_transitions();
        match learner::run_dir::ended(&job.dir, Some(target)) {
            Some(learner::run_dir::Status::Finished) => {
                common::say!("{}: finished, reused", job.label);
                continue;
            }
            _ if job.dir.exists() && !c.train.log_mcap => move_aside(job)?,
            _ if job.dir.exists() => common::say!("{}: unfinished, resuming", job.label),
            _ => {}
        }
        pending.push((target, job));
    }
    // Longest first (a stable sort keeps the given order among equals).
    pending.sort_by_key(|p| std::cmp::Reverse(p.0));
    let mut pending: std::collections::VecDeque<&Job> = pending.into_iter().map(|p| p.1).collect();
    let mut running: Vec<(&Job, Child)> = Vec::new();
    let mut failed = Vec::new();
    let mut stop_sent = false;
    while !running.is_empty() || (!pending.is_empty() && !stop_sent) {
        if stop.load(Ordering::Relaxed) && !stop_sent {
            for (_, child) in &running {
                // SAFETY: kill(2) on our own child's pid.
                unsafe {
                    libc::kill(child.id() as i32, libc::SIGTERM);
                }
            }
            stop_sent = true;
        }
        while !stop_sent && running.len() < parallel.max(1) {
            let Some(job) = pending.pop_front() else { break };
            running.push((job, spawn(&exe, config, job)?));
            common::say!("{}: started", job.label);
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut still = Vec::new();
        for (job, mut child) in running {
            match child.try_wait()? {
                None => still.push((job, child)),
                Some(status) if status.success() => common::say!("{}: done", job.label),
                Some(_) if stop_sent || stop.load(Ordering::Relaxed) => {
                    common::say!("{}: stopped with its checkpoint", job.label)
                }
                Some(status) => {
                    common::say!("{}: failed ({status}); see {}", job.label, log_path(job).display());
                    failed.push(job.label.clone());
                }
            }
        }
        running = still;
    }
    if stop_sent {
        let signal = crate::stop::requested().unwrap_or(libc::SIGTERM);
        let hint = "each run stopped with its checkpoint; the same command resumes them".to_string();
        return Err(crate::stop::Interrupted { what: what.into(), hint, signal }.into());
    }
    if !failed.is_empty() {
        bail!("{} failed: {}", if failed.len() == 1 { "a run" } else { "runs" }, failed.join(", "));
    }
    Ok(())
}

/// `DIR.log` beside the run directory: the child's stderr.
pub fn log_path(job: &Job) -> PathBuf {
    let mut name = job.dir.file_name().unwrap_or_default().to_os_string();
    name.push(".log");
    job.dir.with_file_name(name)
}

fn spawn(exe: &Path, config: &Path, job: &Job) -> Result<Child> {
    if let Some(parent) = job.dir.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("{}: cannot create", parent.display()))?;
    }
    let log = common::files::append(&log_path(job))?;
    let mut cmd = Command::new(exe);
    cmd.arg("run").arg(config).arg("--inline").arg("--run-dir").arg(&job.dir);
    for s in &job.sets {
        cmd.args(["--set", s]);
    }
    // A child stops cleanly (checkpoint, summary "interrupted") if this process dies first.
    crate::run::supervise::die_with_launcher(&mut cmd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .context("cannot start launcher run")
}

/// Refuses runs whose recorded config (config.toml) differs from the one `config` with their
/// `--set`s gives them: a report on them would set their numbers under this config's name.
pub fn check_recorded(config: &Path, jobs: &[Job]) -> Result<()> {
    for job in jobs {
        let Ok(found) = learner::run_dir::read_config(&job.dir) else {
            continue;
        };
        let want = common::config::Config::load(config, &job.sets)?;
        if let Some(difference) = learner::run_dir::first_difference(&found, &want) {
            return Err(ran_another_config(&job.dir, config, difference));
        }
    }
    Ok(())
}

/// The error for a directory whose recorded config is not the one `source` gives it (a
/// `first_difference`): whatever reads it would set its numbers under `source`'s name.
pub fn ran_another_config(dir: &Path, source: &Path, (key, there, here): (String, String, String)) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: ran another config than {} gives it ({key} is {there} there, {here} here); use the config it ran",
        dir.display(),
        source.display()
    )
}

/// A run that cannot resume (no MCAP log): moved to `<dir>.incomplete-<unix time>`.
fn move_aside(job: &Job) -> Result<()> {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let mut name = job.dir.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".incomplete-{secs}"));
    let aside = job.dir.with_file_name(name);
    std::fs::rename(&job.dir, &aside).with_context(|| format!("{}: cannot move aside", job.dir.display()))?;
    common::say!("{}: unfinished run moved to {}", job.label, aside.display());
    Ok(())
}
