//! `launcher pipeline CONFIG --executor slurm`: every unfinished stage of every seed as one
//! `sbatch` job running `launcher pipeline-stage`, chained with `--dependency=afterok:<ids>` (and
//! `--kill-on-invalid-dep=yes`, so what needs a failed stage is cancelled, not left pending),
//! `--cpus-per-task` = the stage's learner threads + actor processes, `--time` from the rates of
//! `--plan`'s calibration when there is one, extra options from `[pipeline] sbatch`; each stage's
//! log is `seed<S>/<stage>/slurm-<job>.log`; a last job (after all, whatever their outcome) writes
//! the report. The run directory must be on a filesystem every node shares. Job ids are kept in
//! `DIR/slurm/jobs.json`: rerunning submits only stages neither finished nor still queued (an
//! unfinished stage resumes from its checkpoint). `--status` shows every stage from the files and
//! `squeue` / `scontrol` (no accounting storage needed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::pipeline::{Pipeline, Stage, StageWork, seed_dir};

/// Where and as whom jobs run (the `--partition` and `--account` of `pipeline` and `sweep`).
#[derive(Default, clap::Args)]
pub struct SlurmOptions {
    /// With --executor slurm: the partition of the jobs.
    #[arg(long)]
    partition: Option<String>,
    /// With --executor slurm: the account the jobs are charged to.
    #[arg(long)]
    account: Option<String>,
}

const JOBS_FILE: &str = "slurm/jobs.json";

fn key(seed: u64, stage: &Stage) -> String {
    format!("seed{seed}/{}", stage.name)
}

pub(crate) fn load_jobs(root: &Path) -> BTreeMap<String, u64> {
    common::files::read_text(root.join(JOBS_FILE)).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default()
}

pub(crate) fn save_jobs(root: &Path, jobs: &BTreeMap<String, u64>) -> Result<()> {
    common::files::create_dir(&root.join("slurm"))?;
    common::files::write_atomic(&root.join(JOBS_FILE), serde_json::to_string_pretty(jobs)?.as_bytes())?;
    Ok(())
}

/// Runs a Slurm command; its stdout, or an error with its stderr.
fn slurm(program: &str, args: &[String]) -> Result<String> {
    let out = Command::new(program).args(args).output().with_context(|| {
        format!("cannot run {program} (is Slurm installed? scripts/slurm-local.sh start sets up one node)")
    })?;
    if !out.status.success() {
        bail!("{program} failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Job id → state (PENDING, RUNNING, ...) of the given jobs Slurm still has in its queue.
pub(crate) fn queued(ids: &[u64]) -> Result<BTreeMap<u64, String>> {
    if ids.is_empty() {
        return Ok(BTreeMap::new());
    }
    let list: Vec<String> = ids.iter().map(u64::to_string).collect();
    // squeue exits non-zero when none of the ids is known any more.
    let out = Command::new("squeue")
        .args(["-h", "-o", "%i %T", "-j", &list.join(",")])
        .output()
        .context("cannot run squeue (is Slurm installed?)")?;
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let (id, state) = l.split_once(' ')?;
            Some((id.parse().ok()?, state.to_string()))
        })
        .collect())
}

/// A finished job's state from `scontrol` (kept for `MinJobAge` after it ends), if it knows it.
pub(crate) fn ended_state(id: u64) -> Option<String> {
    let out = Command::new("scontrol").args(["show", "job", &id.to_string()]).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).map(str::to_string)
}

pub(crate) fn active(state: &str) -> bool {
    matches!(state, "PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED" | "REQUEUED" | "RESIZING")
}

/// A single-quoted shell word.
pub(crate) fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Minutes a stage may run: 1.5 × its estimate from the calibration's rates + 10, if measured.
fn time_limit(p: &Pipeline, root: &Path, seed: u64, stage: &Stage) -> Option<u64> {
    let seconds = crate::pipeline::cost::estimate(p, root, seed, stage)?;
    Some((seconds * 1.5 / 60.0).ceil() as u64 + 10)
}

/// The `sbatch` options every job of ours has: its name, log, working directory, partition, account.
fn job_args(name: &str, log: &Path, opts: &SlurmOptions) -> Result<Vec<String>> {
    let mut args = vec![
        "--parsable".to_string(),
        format!("--job-name={name}"),
        format!("--output={}", log.display()),
        format!("--chdir={}", std::env::current_dir()?.display()),
    ];
    args.extend(opts.partition.iter().map(|v| format!("--partition={v}")));
    args.extend(opts.account.iter().map(|v| format!("--account={v}")));
    Ok(args)
}

/// `sbatch` of one shell command with our options (`job_args`) and `extra` ones; its job id.
pub(crate) fn sbatch(name: &str, log: &Path, opts: &SlurmOptions, extra: &[String], command: &str) -> Result<u64> {
    let mut args = job_args(name, log, opts)?;
    args.extend(extra.iter().cloned());
    args.push(format!("--wrap={command}"));
    let out = slurm("sbatch", &args)?;
    out.trim()
        .split(';')
        .next()
        .and_then(|i| i.parse().ok())
        .with_context(|| format!("sbatch printed {out:?}, not a job id"))
}

/// Submits every stage that is neither finished nor queued, then the report job.
pub fn submit(p: &Pipeline, config: &Path, root: &Path, only: &[String], opts: &SlurmOptions) -> Result<()> {
    std::fs::create_dir_all(root).with_context(|| format!("{}: cannot create", root.display()))?;
    let root = &root.canonicalize()?;
    let config = &config.canonicalize().with_context(|| format!("{}", config.display()))?;
    let exe = std::env::current_exe().context("cannot locate the launcher binary")?;
    let mut jobs = load_jobs(root);
    let known: Vec<u64> = jobs.values().copied().collect();
    let queue = queued(&known)?;
    let stages: Vec<Stage> = p.stages().into_iter().filter(|s| s.selected_by(only)).collect();
    let (mut submitted, mut done, mut waiting) = (Vec::new(), 0, 0);
    // Jobs of this pipeline that are (or will be) running: what a later stage waits for.
    let mut pending: BTreeMap<String, u64> = BTreeMap::new();
    for &seed in &p.settings.seeds {
        for stage in &stages {
            let k = key(seed, stage);
            if p.stage_done(root, seed, stage)? {
                done += 1;
                continue;
            }
            if let Some(&id) = jobs.get(&k)
                && queue.get(&id).is_some_and(|s| active(s))
            {
                pending.insert(k, id);
                waiting += 1;
                continue;
            }
            let dir = seed_dir(root, seed).join(&stage.name);
            std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
            let deps: Vec<String> = stage
                .needs
                .iter()
                .filter_map(|n| pending.get(&format!("seed{seed}/{n}")))
                .map(u64::to_string)
                .collect();
            let cpus = match stage.kind.work() {
                StageWork::Profile | StageWork::HerfMean => 1,
                StageWork::Train => p.stage_config(root, seed, stage)?.train.threads + p.settings.actors as usize,
            };
            let mut args = vec![format!("--cpus-per-task={cpus}")];
            args.push("--kill-on-invalid-dep=yes".into());
            args.extend(time_limit(p, root, seed, stage).map(|m| format!("--time={m}")));
            if !deps.is_empty() {
                args.push(format!("--dependency=afterok:{}", deps.join(":")));
            }
            args.extend(p.settings.sbatch.iter().cloned());
            let command = [
                quote(&exe.display().to_string()),
                "pipeline-stage".into(),
                quote(&config.display().to_string()),
                "--run-dir".into(),
                quote(&root.display().to_string()),
                "--seed".into(),
                seed.to_string(),
                "--stage".into(),
                quote(&stage.name),
            ]
            .join(" ");
            let id = sbatch(&format!("clad-s{seed}-{}", stage.name), &dir.join("slurm-%j.log"), opts, &args, &command)?;
            jobs.insert(k.clone(), id);
            save_jobs(root, &jobs)?;
            pending.insert(k.clone(), id);
            submitted.push(format!("{k} ({id})"));
        }
    }
    if !pending.is_empty() {
        let ids: Vec<String> = pending.values().map(u64::to_string).collect();
        let report = [
            quote(&exe.display().to_string()),
            "report".into(),
            quote(&config.display().to_string()),
            "--run-dir".into(),
            quote(&root.display().to_string()),
        ]
        .join(" ");
        let after = [format!("--dependency=afterany:{}", ids.join(":"))];
        let id = sbatch("clad-report", &root.join("slurm/report-%j.log"), opts, &after, &report)?;
        jobs.insert("report".into(), id);
        save_jobs(root, &jobs)?;
    }
    common::say!(
        "pipeline: submitted {} job(s){}; {done} stage(s) already done, {waiting} still queued; \
         `launcher pipeline {} --status --run-dir {}` shows progress",
        submitted.len(),
        if submitted.is_empty() { String::new() } else { format!(": {}", submitted.join(", ")) },
        config.display(),
        root.display()
    );
    Ok(())
}

/// A run that wrote epochs but no summary and has no process: killed, or its machine stopped.
/// Whether it resumes: a checkpoint among those its own config keeps.
fn cut(dir: &Path, wrote_epochs: bool) -> Option<String> {
    if !wrote_epochs {
        return None;
    }
    let keep = learner::run_dir::read_config(dir).map_or(1, |c| c.train.keep_checkpoints);
    Some(match learner::run_dir::has_checkpoint(dir, keep) {
        true => "cut without a summary, resumes from its checkpoint".into(),
        false => "cut without a summary before its first checkpoint, starts again".into(),
    })
}

/// One line per stage: done, running, queued, interrupted, failed or not started, with the epoch
/// a stage that is not done has reached.
pub fn status(p: &Pipeline, root: &Path) -> Result<Vec<(String, String)>> {
    let jobs = load_jobs(root);
    let queue = queued(&jobs.values().copied().collect::<Vec<_>>())?;
    let mut rows = Vec::new();
    for &seed in &p.settings.seeds {
        for stage in p.stages() {
            let k = key(seed, &stage);
            let dir: PathBuf = seed_dir(root, seed).join(&stage.name);
            let job = jobs.get(&k).copied();
            let from_files = match p.stage_done(root, seed, &stage)? {
                true => Some(match p.recorded_difference(root, seed, &stage) {
                    None => "done".to_string(),
                    Some((key, there, here)) => {
                        format!("done with another config ({key} is {there} there, {here} here)")
                    }
                }),
                false => learner::run_dir::ended(&dir, None).map(|s| format!("{s:?}").to_lowercase()),
            };
            let local = learner::run_dir::lock_holder(&dir);
            let last = learner::run_dir::last_metrics(&dir);
            let state = match (job.and_then(|id| queue.get(&id)), from_files) {
                (Some(s), _) if s == "RUNNING" => "running".to_string(),
                // Run here (`launcher pipeline`, not Slurm): its process holds the stage's lock.
                (_, f) if local.is_some() && f.as_deref() != Some("done") => {
                    format!("running (pid {})", local.unwrap_or_default())
                }
                (Some(s), _) if active(s) => format!("queued ({})", s.to_lowercase()),
                (_, Some(f)) => f,
                (Some(s), None) => s.to_lowercase(),
                (None, None) => match job.and_then(ended_state) {
                    Some(s) if s == "COMPLETED" => "ended without a result (see its log)".into(),
                    Some(s) => format!("failed ({})", s.to_lowercase()),
                    None if job.is_some() => "ended (see its log)".into(),
                    None => cut(&dir, last.is_some()).unwrap_or_else(|| "not started".into()),
                },
            };
            // How far a stage that is not done has come (none before its first epoch).
            let progress = match last.and_then(|m| m["epoch"].as_u64()) {
                Some(epoch) if state != "done" => {
                    format!(", epoch {epoch} of {}", p.stage_config(root, seed, &stage)?.train.epochs)
                }
                _ => String::new(),
            };
            let job = job.map_or(String::new(), |id| format!(" [job {id}]"));
            rows.push((k, format!("{state}{progress}{job}")));
        }
    }
    Ok(rows)
}

/// Independent runs (`launcher sweep --executor slurm`): each job neither finished nor queued as
/// one `sbatch` job running `launcher run CONFIG --inline` (its log `<run dir>.slurm-<job>.log`
/// beside the run), then `report` (a shell command) once all have ended. Job ids are kept in
/// `ROOT/slurm/jobs.json` by run directory. Returns how many were submitted.
pub fn submit_runs(
    config: &Path,
    jobs: &[crate::run::jobs::Job],
    root: &Path,
    opts: &SlurmOptions,
    report: &str,
) -> Result<usize> {
    let exe = std::env::current_exe().context("cannot locate the launcher binary")?;
    let mut ids = load_jobs(root);
    let queue = queued(&ids.values().copied().collect::<Vec<_>>())?;
    let (mut submitted, mut done, mut waiting) = (0, 0, Vec::new());
    for job in jobs {
        let c = common::config::Config::load(config, &job.sets)?;
        let k = job.dir.strip_prefix(root).unwrap_or(&job.dir).display().to_string();
        if learner::run_dir::ended(&job.dir, Some(c.total_transitions())) == Some(learner::run_dir::Status::Finished) {
            done += 1;
            continue;
        }
        if let Some(&id) = ids.get(&k)
            && queue.get(&id).is_some_and(|s| active(s))
        {
            waiting.push(id.to_string());
            continue;
        }
        if let Some(parent) = job.dir.parent() {
            std::fs::create_dir_all(parent).with_context(|| format!("{}: cannot create", parent.display()))?;
        }
        let mut command = vec![quote(&exe.display().to_string()), "run".into(), quote(&config.display().to_string())];
        command.extend(["--inline".into(), "--run-dir".into(), quote(&job.dir.display().to_string())]);
        for set in &job.sets {
            command.extend(["--set".into(), quote(set)]);
        }
        let mut log = job.dir.file_name().unwrap_or_default().to_os_string();
        log.push(".slurm-%j.log");
        let extra = [format!("--cpus-per-task={}", c.train.threads)];
        let id = sbatch(
            &format!("clad-{}", k.replace('/', "-")),
            &job.dir.with_file_name(log),
            opts,
            &extra,
            &command.join(" "),
        )?;
        common::say!("{}: submitted (job {id})", job.label);
        ids.insert(k, id);
        save_jobs(root, &ids)?;
        waiting.push(id.to_string());
        submitted += 1;
    }
    if !waiting.is_empty() {
        let after = [format!("--dependency=afterany:{}", waiting.join(":"))];
        let id = sbatch("clad-sweep-report", &root.join("slurm/report-%j.log"), opts, &after, report)?;
        ids.insert("report".into(), id);
        save_jobs(root, &ids)?;
    }
    common::say!(
        "sweep: submitted {submitted} job(s); {done} run(s) already finished, {} still queued",
        waiting.len() - submitted
    );
    Ok(submitted)
}

/// One line per run: finished, running, queued, interrupted, failed or not started.
pub fn runs_status(jobs: &[crate::run::jobs::Job], root: &Path) -> Result<Vec<(String, String)>> {
    let ids = load_jobs(root);
    let queue = queued(&ids.values().copied().collect::<Vec<_>>())?;
    let mut rows = Vec::new();
    for job in jobs {
        let k = job.dir.strip_prefix(root).unwrap_or(&job.dir).display().to_string();
        let id = ids.get(&k).copied();
        let from_files = learner::run_dir::ended(&job.dir, None).map(|s| format!("{s:?}").to_lowercase());
        let state = match (id.and_then(|id| queue.get(&id)), from_files) {
            (Some(s), _) if active(s) => s.to_lowercase(),
            (_, Some(f)) => f,
            (_, None) if learner::run_dir::lock_holder(&job.dir).is_some() => "running (here)".into(),
            (_, None) => match id.and_then(ended_state) {
                Some(s) => format!("ended without a result ({})", s.to_lowercase()),
                None => {
                    let wrote_epochs = learner::run_dir::last_metrics(&job.dir).is_some();
                    cut(&job.dir, wrote_epochs).unwrap_or_else(|| "not started".into())
                }
            },
        };
        rows.push((k, format!("{state}{}", id.map_or(String::new(), |id| format!(" [job {id}]")))));
    }
    Ok(rows)
}
