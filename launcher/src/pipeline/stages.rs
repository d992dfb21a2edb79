//! Running a pipeline's stages (`pipeline.rs` defines them): one after another in this process,
//! or `--jobs N` at once through the scheduler, then the report; a stage's result reused when its
//! directory holds it for the same config.

use std::path::Path;

use anyhow::{Context, Result, bail};
use common::config::Config;
use common::files::write_atomic;
use learner::run_dir::CONFIG_FILE;

use crate::pipeline::{Pipeline, Stage, StageWork, seed_dir};

/// Runs every stage of every seed that is not already done (or only the stages in `only`),
/// `jobs` at once (1: in this process, one after another), then writes the report.
pub fn run(p: &Pipeline, root: &Path, only: &[String], jobs: usize) -> Result<()> {
    let _lock = lock(root)?;
    p.prepare(root, only)?;
    if jobs > 1 {
        return crate::pipeline::schedule::run(p, &p.path, root, only, jobs);
    }
    let stages = p.stages();
    crate::stop::flag()?;
    for &seed in &p.settings.seeds {
        for stage in stages.iter().filter(|s| s.selected_by(only)) {
            crate::stop::check(
                || format!("the pipeline (before seed {seed} stage {})", stage.name),
                || "the same command runs what is left".into(),
            )?;
            run_stage(p, root, seed, stage)?;
        }
    }
    let report = crate::report::write(root, p)?;
    common::say!("pipeline: report at {}", report.display());
    Ok(())
}

/// The pipeline's own lock file in its directory (each stage's run directory has its own too).
pub const PIPELINE_LOCK_FILE: &str = "pipeline.lock";

/// Held while a pipeline runs or submits in `root`: a second pipeline command on the same directory
/// is refused with the holder's pid, before either touches a stage.
pub fn lock(root: &Path) -> Result<learner::run_dir::RunLock> {
    std::fs::create_dir_all(root)
        .with_context(|| format!("{}: cannot create the pipeline directory", root.display()))?;
    learner::run_dir::RunLock::acquire_file(root, PIPELINE_LOCK_FILE, "another pipeline")
}

/// One stage of one seed, once its inputs are finished: reused if its directory holds the result
/// for the same config, resumed if it holds an unfinished run of it, else run.
pub fn run_stage(p: &Pipeline, root: &Path, seed: u64, stage: &Stage) -> Result<()> {
    let dir = seed_dir(root, seed).join(&stage.name);
    let stages = p.stages();
    for need in &stage.needs {
        let need_stage = stages.iter().find(|s| &s.name == need).expect("needs name stages");
        if !p.stage_done(root, seed, need_stage)? {
            let needed = seed_dir(root, seed).join(need);
            bail!("seed {seed} stage {}: needs stage {need} finished in {}", stage.name, needed.display());
        }
    }
    match stage.kind.work() {
        StageWork::Profile => return run_profile(p, root, seed, &dir),
        StageWork::HerfMean => return run_herf_mean(p, root, seed, stage, &dir),
        StageWork::Train => {}
    }
    if stage.task.is_some() {
        crate::pipeline::herf_mean::check_not_together(dir.parent().expect("a task stage is under its HERF stage"))?;
    }
    let config = p.stage_config(root, seed, stage)?;
    relocate(&dir, &config, root)?;
    if finished(&dir, &config)? {
        common::say!("pipeline: seed {seed} {}: done, reused", stage.name);
        return Ok(());
    }
    common::say!("pipeline: seed {seed} {}: running {} epochs", stage.name, config.train.epochs);
    let actors = (p.settings.actors > 0).then_some(p.settings.actors);
    crate::run::experiment::run(&config, &dir, actors).with_context(|| format!("seed {seed} stage {}", stage.name))
}

/// Reward profiles of the original discriminator and every student (thesis Figure 12.2).
fn run_profile(p: &Pipeline, root: &Path, seed: u64, dir: &Path) -> Result<()> {
    let input = p.profile_input(root, seed)?;
    if learner::profile::finished(dir, &input)? {
        common::say!("pipeline: seed {seed} profile: done, reused");
        return Ok(());
    }
    move_aside(dir)?;
    common::say!("pipeline: seed {seed} profile: scoring {} lines", input.spec.pairs);
    learner::profile::run(&input, dir)
}

/// HERF's tasks trained apart, written as one HERF run (their runs are its needs, finished).
fn run_herf_mean(p: &Pipeline, root: &Path, seed: u64, stage: &Stage, dir: &Path) -> Result<()> {
    let tasks = crate::pipeline::herf_tasks(stage);
    if p.stage_done(root, seed, stage)? {
        common::say!("pipeline: seed {seed} {}: done, reused", stage.name);
        return Ok(());
    }
    crate::pipeline::herf_mean::write(dir, &tasks).with_context(|| format!("seed {seed} stage {}", stage.name))?;
    common::say!("pipeline: seed {seed} {}: the mean of its {} tasks trained apart", stage.name, tasks.len());
    Ok(())
}

/// `relocated`, written: config.toml takes the new paths (the summary the new file's CRC), and a
/// line says so.
fn relocate(dir: &Path, want: &Config, root: &Path) -> Result<()> {
    let path = dir.join(CONFIG_FILE);
    let Ok(found) = learner::run_dir::read_config(dir) else { return Ok(()) };
    let Some((moved, old_root)) = crate::pipeline::relocated(&found, want, root) else { return Ok(()) };
    let text = learner::run_dir::config_text(dir, &moved);
    write_atomic(&path, text.as_bytes())?;
    let summary_path = dir.join(learner::run_dir::SUMMARY_FILE);
    if let Ok(mut summary) =
        serde_json::from_str::<serde_json::Value>(&common::files::read_text(&summary_path).unwrap_or_default())
        && summary["files"].get(CONFIG_FILE).is_some()
    {
        summary["files"][CONFIG_FILE] = learner::run_dir::file_checksum(&summary, text.as_bytes()).into();
        write_atomic(&summary_path, serde_json::to_string_pretty(&summary)?.as_bytes())?;
    }
    common::say!(
        "{}: its inputs were in {} (a copied pipeline directory); config.toml now names them in {}",
        dir.display(),
        old_root.display(),
        root.display()
    );
    Ok(())
}

/// Whether `dir` holds a finished run of `config`. A finished run of another config is an error
/// (it is the user's data); an unfinished one of another config is moved aside, of the same
/// config left to be resumed.
fn finished(dir: &Path, config: &Config) -> Result<bool> {
    if !dir.exists() {
        return Ok(false);
    }
    // No config: not a run (HERF's tasks trained apart, say): moved aside like another config's.
    let found = learner::run_dir::read_config(dir).ok();
    let difference = found.as_ref().map(|f| learner::run_dir::first_difference(f, config));
    let ended = learner::run_dir::ended(dir, Some(config.total_transitions()));
    if found.is_none() || ended != Some(learner::run_dir::Status::Finished) {
        if difference.as_ref().is_none_or(|d| d.is_some()) {
            move_aside(dir)?;
        }
        return Ok(false);
    }
    if let Some(Some((key, there, here))) = difference {
        bail!(
            "{}: finished with a different config ({key} is {there} there, {here} here); move it away or use another --run-dir",
            dir.display()
        );
    }
    Ok(true)
}

/// Renames a stage directory without a finished run of its config to
/// `<name>.incomplete-<unix time>`; one that holds nothing but Slurm job logs (written before the
/// job's stage starts) stays.
fn move_aside(dir: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    let slurm_log = |n: &str| n.starts_with("slurm-") && n.ends_with(".log");
    if entries.filter_map(|e| e.ok()).all(|e| slurm_log(&e.file_name().to_string_lossy())) {
        return Ok(());
    }
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let aside = dir.with_file_name(format!("{name}.incomplete-{secs}"));
    std::fs::rename(dir, &aside).with_context(|| format!("{}: cannot move aside", dir.display()))?;
    common::say!("pipeline: moved {} aside to {} (no finished run of this config)", dir.display(), aside.display());
    Ok(())
}
