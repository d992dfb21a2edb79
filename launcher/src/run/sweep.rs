//! `launcher sweep CONFIG --grid KEY=V1,V2 [--grid …] --seeds 0,1,2`: every combination of the
//! grids' values (an arm) × every seed, as independent runs (`jobs`: `--jobs` at once, longest
//! first, finished runs reused, cut ones resumed, Ctrl-C stops them with their checkpoints), one
//! directory per arm named by its settings (`DIR/sac.alpha=0.1,sac.tau=0.01/seed0`), then
//! `DIR/report.md` and `DIR/curves.svg`: per arm the chosen metric's final value per seed, their
//! mean, 95 % bootstrap interval (2+ seeds), IQM (4+), wall-clock, and its curves over env steps.
//! Every arm's config is loaded before any run starts: an unknown key or a value the config
//! refuses fails in one line naming it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::config::Config;
use common::stats::{MIN_RUNS_FOR_IQM, REPS};
use serde_json::Value;

use crate::args::Executor;
use crate::report::Series;
use crate::report::over_seeds::{OverSeeds, number};
use crate::run::jobs::Job;

/// One `--grid KEY=V1,V2,…`: a config key and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    key: String,
    values: Vec<String>,
}

/// `KEY=V1,V2`: values split at commas outside brackets (`sac.hidden=[64,64],[256,256]`).
pub fn parse_grid(text: &str) -> Result<Grid, String> {
    let (key, list) = text.split_once('=').ok_or_else(|| format!("{text:?}: expected KEY=V1,V2,…"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(format!("{text:?}: no key"));
    }
    let (mut values, mut depth, mut current) = (Vec::new(), 0i32, String::new());
    for c in list.chars() {
        match c {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            _ => {}
        }
        if c == ',' && depth == 0 {
            values.push(std::mem::take(&mut current));
        } else {
            current.push(c);
        }
    }
    values.push(current);
    let values: Vec<String> = values.into_iter().map(|v| v.trim().to_string()).collect();
    if values.iter().any(String::is_empty) {
        return Err(format!("--grid {key}: an empty value (expected {key}=V1,V2,…)"));
    }
    Ok(Grid { key: key.to_string(), values })
}

/// One combination of the grids' values.
#[derive(Clone, Debug, PartialEq)]
pub struct Arm {
    /// `key=value` per grid, in the grids' order: its `--set`s.
    sets: Vec<String>,
}

impl Arm {
    /// Its name and directory: the settings joined by commas (`/` would make a subdirectory).
    pub fn name(&self) -> String {
        if self.sets.is_empty() {
            return "base".into();
        }
        self.sets.join(",").replace('/', "_")
    }
}

/// Every combination, the last grid varying fastest.
pub fn arms(grids: &[Grid]) -> Vec<Arm> {
    grids.iter().fold(vec![Arm { sets: Vec::new() }], |arms, g| {
        arms.iter()
            .flat_map(|a| {
                g.values.iter().map(move |v| {
                    let mut sets = a.sets.clone();
                    sets.push(format!("{}={v}", g.key));
                    Arm { sets }
                })
            })
            .collect()
    })
}

/// `launcher sweep`: a grid of settings × seeds, each as a `launcher run --inline`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// An experiment config (see configs/).
    config: PathBuf,
    /// A key and its values, e.g. --grid sac.alpha=0.05,0.1 (repeat for more keys: every
    /// combination is an arm).
    #[arg(long = "grid", value_name = "KEY=V1,V2,...", required = true, value_parser = parse_grid)]
    grids: Vec<Grid>,
    #[arg(long, value_delimiter = ',', default_value = "0")]
    seeds: Vec<u64>,
    /// Where the arms go (default: runs/sweep-<config name>); reused to resume.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Applied to every arm, as for `run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Runs at once (one core each).
    #[arg(long, default_value_t = 1, value_parser = crate::args::count::<1, 4096>)]
    jobs: usize,
    /// The metric the report's table and curves show (its final value per run).
    #[arg(long, default_value = common::metrics::EVAL_RETURN)]
    metric: String,
    /// local: run here (--jobs at once); slurm: submit each unfinished run as an sbatch job
    /// (and one that writes the report after them) and return.
    #[arg(long, value_enum, default_value = "local", conflicts_with = "jobs")]
    executor: Executor,
    #[command(flatten)]
    slurm: crate::pipeline::slurm::SlurmOptions,
    /// Print every run's state (finished, running, queued, interrupted, failed, not started) and exit.
    #[arg(long)]
    status: bool,
    /// Only rewrite DIR/report.md and curves.svg from the runs that finished.
    #[arg(long, conflicts_with = "status")]
    report_only: bool,
}

impl SweepArgs {
    /// Whether this use runs the sweep here or submits it (not --status or --report-only).
    pub fn must_finish(&self) -> bool {
        !self.status && !self.report_only
    }

    pub fn run(self) -> Result<()> {
        let root = self.run_dir.clone().unwrap_or_else(|| {
            let stem = self.config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            PathBuf::from("runs").join(format!("sweep-{stem}"))
        });
        let plan = plan(&self.config, &self.grids, &self.seeds, &self.sets, &root)?;
        let jobs: Vec<Job> = plan.iter().flat_map(|(_, jobs)| jobs.iter().cloned()).collect();
        let arms: Vec<(Arm, Vec<(u64, PathBuf)>)> = plan
            .iter()
            .map(|(a, jobs)| (a.clone(), self.seeds.iter().copied().zip(jobs.iter().map(|j| j.dir.clone())).collect()))
            .collect();
        if self.status {
            for (run, state) in crate::pipeline::slurm::runs_status(&jobs, &root)? {
                common::out!("{run}: {state}")?;
            }
            return Ok(());
        }
        if self.report_only {
            crate::run::jobs::check_recorded(&self.config, &jobs)?;
            common::out!("{}", write_report(&root, &self.config, &arms, &self.metric)?.display())?;
            return Ok(());
        }
        if self.executor == Executor::Slurm {
            return self.submit(&root);
        }
        let ran = crate::run::jobs::run(&self.config, &jobs, self.jobs, "the sweep");
        // The report covers whatever finished, also after a stop or a failure.
        let report = write_report(&root, &self.config, &arms, &self.metric);
        ran?;
        common::say_out!("{}", report?.display());
        Ok(())
    }

    /// Every unfinished run as an sbatch job, then the report job: the config and directory by
    /// absolute path (jobs may start elsewhere), the same command with --report-only.
    fn submit(&self, root: &Path) -> Result<()> {
        std::fs::create_dir_all(root).with_context(|| format!("{}: cannot create", root.display()))?;
        let root = root.canonicalize()?;
        let config = self.config.canonicalize().with_context(|| format!("{}", self.config.display()))?;
        let jobs: Vec<Job> =
            plan(&config, &self.grids, &self.seeds, &self.sets, &root)?.into_iter().flat_map(|p| p.1).collect();
        let q = crate::pipeline::slurm::quote;
        let exe = std::env::current_exe().context("cannot locate the launcher binary")?;
        let mut report = vec![q(&exe.display().to_string()), "sweep".into(), q(&config.display().to_string())];
        for g in &self.grids {
            report.extend(["--grid".into(), q(&format!("{}={}", g.key, g.values.join(",")))]);
        }
        let seeds: Vec<String> = self.seeds.iter().map(u64::to_string).collect();
        report.extend(["--seeds".into(), seeds.join(","), "--run-dir".into(), q(&root.display().to_string())]);
        for set in &self.sets {
            report.extend(["--set".into(), q(set)]);
        }
        report.extend(["--metric".into(), q(&self.metric), "--report-only".into()]);
        crate::pipeline::slurm::submit_runs(&config, &jobs, &root, &self.slurm, &report.join(" "))?;
        common::say!(
            "`launcher sweep {} … --status --run-dir {}` shows progress",
            self.config.display(),
            root.display()
        );
        Ok(())
    }
}

/// Each arm and its runs (one per seed), every config loaded and validated first.
fn plan(config: &Path, grids: &[Grid], seeds: &[u64], sets: &[String], root: &Path) -> Result<Vec<(Arm, Vec<Job>)>> {
    let mut keys: Vec<&str> = grids.iter().map(|g| g.key.as_str()).collect();
    keys.sort();
    if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
        bail!("--grid {}: given twice", w[0]);
    }
    for g in grids {
        crate::args::distinct(&format!("--grid {}", g.key), &g.values)?;
    }
    if seeds.is_empty() {
        bail!("--seeds: no seed");
    }
    crate::args::distinct("--seeds", seeds)?;
    let mut taken: Vec<(&str, &str)> = grids.iter().map(|g| (g.key.as_str(), "--grid")).collect();
    taken.push(("seed", "--seeds"));
    crate::args::sets_not_taken(sets, &taken)?;
    let mut out = Vec::new();
    let mut names = std::collections::BTreeSet::new();
    for arm in arms(grids) {
        if !names.insert(arm.name()) {
            bail!("two arms would share the directory {}", root.join(arm.name()).display());
        }
        let mut jobs = Vec::new();
        for &seed in seeds {
            let mut all: Vec<String> = sets.to_vec();
            all.extend(arm.sets.iter().cloned());
            all.push(format!("seed={seed}"));
            Config::load(config, &all).with_context(|| format!("arm {}", arm.name()))?;
            let dir = root.join(arm.name()).join(format!("seed{seed}"));
            jobs.push(Job { label: format!("{} seed {seed}", arm.name()), dir, sets: all });
        }
        out.push((arm, jobs));
    }
    Ok(out)
}

/// One finished run: the metric's (env steps, value) per epoch where it was measured, and
/// its wall-clock.
struct RunCurve {
    seed: u64,
    points: Vec<(f64, f64)>,
    wall_s: Option<f64>,
}

fn read_run(dir: &Path, seed: u64, metric: &str) -> Result<RunCurve> {
    let rows = crate::tools::plot::read_metrics(dir)?;
    let points = rows.iter().filter_map(|r| Some((r.get("env_steps")?.as_f64()?, r.get(metric)?.as_f64()?))).collect();
    let wall_s = rows.last().and_then(|r| r.get(common::metrics::WALL_S)).and_then(Value::as_f64);
    Ok(RunCurve { seed, points, wall_s })
}

/// `42 s`, `12.5 min`, `3.2 h`.
fn duration(seconds: f64) -> String {
    match seconds {
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.1} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

/// `DIR/report.md` and `DIR/curves.svg` from the finished runs of every arm.
fn write_report(root: &Path, config: &Path, arms: &[(Arm, Vec<(u64, PathBuf)>)], metric: &str) -> Result<PathBuf> {
    std::fs::create_dir_all(root).with_context(|| format!("{}: cannot create", root.display()))?;
    let mut boot = OverSeeds::new();
    let mut table = String::new();
    let column = format!("{metric} (final) per seed");
    let names = ["arm", "seeds finished", &column, "mean", "95 % interval", "IQM", "wall-clock per run"];
    crate::report::header(&mut table, &names);
    let mut series = Vec::new();
    for (arm, runs) in arms {
        let mut done = Vec::new();
        for (seed, dir) in runs {
            if learner::run_dir::ended(dir, None) == Some(learner::run_dir::Status::Finished) {
                done.push(read_run(dir, *seed, metric)?);
            }
        }
        let finals: Vec<(u64, f64)> = done.iter().filter_map(|r| Some((r.seed, r.points.last()?.1))).collect();
        let summary = boot.summary(&finals.iter().map(|f| f.1).collect::<Vec<_>>());
        let per_seed: Vec<String> = finals.iter().map(|(s, v)| format!("{s}: {v:.1}")).collect();
        let walls: Vec<f64> = done.iter().filter_map(|r| r.wall_s).collect();
        let wall = (!walls.is_empty()).then(|| walls.iter().sum::<f64>() / walls.len() as f64);
        let cells = [
            arm.name(),
            format!("{}/{}", done.len(), runs.len()),
            if per_seed.is_empty() { "—".into() } else { per_seed.join(", ") },
            number(summary.mean, 1),
            summary.interval_cell(1, "—"),
            number(summary.iqm, 1),
            wall.map(duration).unwrap_or_else(|| "—".into()),
        ];
        crate::report::row(&mut table, &cells);
        series.push(Series {
            label: format!("{} ({} seeds)", arm.name(), done.len()),
            per_seed: done.into_iter().map(|r| r.points).collect(),
        });
    }
    let caption = format!("{metric}; {}", crate::report::band_note(&series));
    crate::report::svg(&root.join("curves.svg"), "sweep", "env steps", &[(caption, series)])?;
    let text = format!(
        "# Sweep of {}\n\nWritten by `launcher sweep`. One row per arm (its settings), the final `{metric}` of each \
         finished seed; mean over seeds, its 95 % percentile-bootstrap interval (2 or more seeds, {REPS} resamples, \
         seeded), the interquartile mean ({} or more seeds); wall-clock as measured (other jobs may have run beside).\n\n{table}\n![curves](curves.svg)\n",
        config.display(),
        MIN_RUNS_FOR_IQM
    );
    let path = root.join("report.md");
    common::files::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_split_at_commas_outside_brackets_and_refuse_empty_values() {
        let g = parse_grid("sac.hidden=[64,64], [256,256]").unwrap();
        assert_eq!(g, Grid { key: "sac.hidden".into(), values: vec!["[64,64]".into(), "[256,256]".into()] });
        assert_eq!(parse_grid("sac.alpha=0.1").unwrap().values, ["0.1"]);
        assert_eq!(
            parse_grid("sac.alpha=").unwrap_err(),
            "--grid sac.alpha: an empty value (expected sac.alpha=V1,V2,…)"
        );
        assert_eq!(
            parse_grid("sac.alpha=0.1,,0.2").unwrap_err(),
            "--grid sac.alpha: an empty value (expected sac.alpha=V1,V2,…)"
        );
        assert_eq!(parse_grid("sac.alpha").unwrap_err(), "\"sac.alpha\": expected KEY=V1,V2,…");
    }

    #[test]
    fn arms_are_every_combination_named_by_their_settings() {
        let grids = [parse_grid("a=1,2").unwrap(), parse_grid("b=x,y,z").unwrap()];
        let names: Vec<String> = arms(&grids).iter().map(Arm::name).collect();
        assert_eq!(names, ["a=1,b=x", "a=1,b=y", "a=1,b=z", "a=2,b=x", "a=2,b=y", "a=2,b=z"]);
        let paths = arms(&[parse_grid("finetune.policy=runs/a.ckpt").unwrap()]);
        assert_eq!(paths[0].name(), "finetune.policy=runs_a.ckpt");
        assert_eq!(paths[0].sets, ["finetune.policy=runs/a.ckpt"]);
    }
}
