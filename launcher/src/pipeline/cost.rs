//! `launcher pipeline CONFIG --plan [--cores C]`: what the pipeline costs before it runs — each
//! stage's seconds from rates measured on this machine, the critical path, and the makespan on C
//! cores. Rates come from a calibration: the chain of one seed with every stage cut to a few
//! epochs (validation only in the last), run in `DIR/plan-calibration/`; per stage the seconds of
//! one training epoch (the one before the last) and of one validation (the last epoch's extra).
//! A calibration made with the same pipeline file is reused.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use common::sim::tasks::HERF_TASKS;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::pipeline::{Pipeline, Stage, StageKind, StageWork, seed_dir};

/// Seconds per training epoch and per validation of one stage; the profile stage: its whole run.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Rate {
    train_epoch_s: f64,
    eval_s: f64,
}

#[derive(Serialize, Deserialize)]
struct Calibration {
    pipeline: String,
    rates: BTreeMap<String, Rate>,
}

/// Epoch ends (`time/wall_s`) of a calibration stage.
/// Each epoch's `time/wall_s` and, if it validated, its `time/eval_s`.
fn walls(dir: &Path) -> Result<Vec<(f64, Option<f64>)>> {
    let text = common::files::read_text(dir.join(learner::run_dir::METRICS_FILE))
        .with_context(|| format!("{}: no metrics", dir.display()))?;
    Ok(text
        .lines()
        .filter_map(|l| {
            let m = serde_json::from_str::<Value>(l).ok()?;
            Some((m[common::metrics::WALL_S].as_f64()?, m[common::metrics::EVAL_S].as_f64()))
        })
        .collect())
}

/// Measures every stage of one seed in `root` (reusing a calibration of the same pipeline file).
fn calibrate(p: &Pipeline, root: &Path) -> Result<BTreeMap<String, Rate>> {
    let pipeline_text = common::files::read_text(&p.path)?;
    let file = root.join("calibration.json");
    if let Some(c) = common::files::read_text(&file).ok().and_then(|t| serde_json::from_str::<Calibration>(&t).ok())
        && c.pipeline == pipeline_text
    {
        common::say!("plan: rates from {}", file.display());
        return Ok(c.rates);
    }
    let _ = std::fs::remove_dir_all(root);
    let cal = p.for_calibration();
    let seed = cal.settings.seeds[0];
    let mut rates = BTreeMap::new();
    for stage in cal.stages() {
        // HERF's tasks trained apart run at one rate, the first task's, measured once per agent;
        // their mean takes no time worth measuring (and is not run: the other tasks are not).
        let first_task = stage.name.split_once('/').map(|(herf, _)| format!("{herf}/{}", HERF_TASKS[0].name));
        if let Some(rate) = first_task.and_then(|t| rates.get(&t).copied()) {
            rates.insert(stage.name.clone(), rate);
            continue;
        }
        if stage.kind == StageKind::HerfMean {
            rates.insert(stage.name.clone(), Rate { train_epoch_s: 0.0, eval_s: 0.0 });
            continue;
        }
        common::say!("plan: calibrating {} ({} epochs)", stage.name, cal.stage_epochs(&stage));
        let start = Instant::now();
        crate::pipeline::stages::run_stage(&cal, root, seed, &stage)?;
        let rate = match stage.kind.work() {
            StageWork::Profile | StageWork::HerfMean => {
                Rate { train_epoch_s: start.elapsed().as_secs_f64(), eval_s: 0.0 }
            }
            StageWork::Train => {
                let w = walls(&seed_dir(root, seed).join(&stage.name))?;
                let n = w.len();
                anyhow::ensure!(n >= 3, "{}: calibration needs 3 epochs, has {n}", stage.name);
                // Epochs after the first (its start-up is not a rate), each less its validation's
                // own time (`time/eval_s`; fine-tuning validates every epoch).
                let evals: Vec<f64> = w[1..].iter().filter_map(|(_, e)| *e).collect();
                let eval_s = if evals.is_empty() { 0.0 } else { evals.iter().sum::<f64>() / evals.len() as f64 };
                let train = w.windows(2).map(|p| p[1].0 - p[0].0 - p[1].1.unwrap_or(0.0)).sum::<f64>() / (n - 1) as f64;
                Rate { train_epoch_s: train.max(0.0), eval_s }
            }
        };
        rates.insert(stage.name.clone(), rate);
    }
    let text = serde_json::to_string_pretty(&Calibration { pipeline: pipeline_text, rates: rates.clone() })?;
    common::files::write_atomic(&file, text.as_bytes())?;
    Ok(rates)
}

/// A stage's seconds from the rates of a calibration already in `root`/plan-calibration (none if
/// `--plan` has not measured this pipeline file).
pub fn estimate(p: &Pipeline, root: &Path, seed: u64, stage: &Stage) -> Option<f64> {
    let text = common::files::read_text(root.join("plan-calibration/calibration.json")).ok()?;
    let c: Calibration = serde_json::from_str(&text).ok()?;
    if c.pipeline != common::files::read_text(&p.path).ok()? {
        return None;
    }
    seconds(p, root, seed, stage, &c.rates).ok().map(|(s, _)| s)
}

/// A stage's seconds at `rates`, and the learner threads it uses.
fn seconds(
    p: &Pipeline,
    root: &Path,
    seed: u64,
    stage: &Stage,
    rates: &BTreeMap<String, Rate>,
) -> Result<(f64, usize)> {
    let rate = rates.get(&stage.name).with_context(|| format!("no rate for stage {}", stage.name))?;
    Ok(match stage.kind.work() {
        StageWork::Profile | StageWork::HerfMean => (rate.train_epoch_s, 1),
        StageWork::Train => {
            let c = p.stage_config(root, seed, stage)?;
            let evals = c.train.epochs.div_ceil(c.train.eval_every);
            (c.train.epochs as f64 * rate.train_epoch_s + evals as f64 * rate.eval_s, c.train.threads)
        }
    })
}

/// One stage of one seed, planned.
struct Planned {
    seed: u64,
    stage: Stage,
    seconds: f64,
    cores: usize,
    needs: Vec<usize>,
}

/// List scheduling of `jobs` on `cores`: whenever cores are free, the ready stage with the longest
/// remaining chain starts (as `--jobs` does). Returns the makespan.
fn makespan(jobs: &[Planned], chain: &[f64], cores: usize) -> f64 {
    let mut start: Vec<Option<f64>> = vec![None; jobs.len()];
    let mut end = vec![f64::INFINITY; jobs.len()];
    let mut now = 0.0f64;
    let mut done = 0;
    while done < jobs.len() {
        let busy: usize = (0..jobs.len()).filter(|&i| start[i].is_some() && end[i] > now).map(|i| jobs[i].cores).sum();
        let ready = (0..jobs.len())
            .filter(|&i| start[i].is_none() && jobs[i].needs.iter().all(|&j| end[j] <= now))
            .max_by(|&a, &b| chain[a].total_cmp(&chain[b]));
        match ready {
            Some(i) if busy + jobs[i].cores.min(cores) <= cores => {
                start[i] = Some(now);
                end[i] = now + jobs[i].seconds;
            }
            _ => {
                // Nothing more fits now: jump to the next stage end.
                now = (0..jobs.len())
                    .filter(|&i| start[i].is_some() && end[i] > now)
                    .map(|i| end[i])
                    .fold(f64::INFINITY, f64::min);
                done = (0..jobs.len()).filter(|&i| end[i] <= now).count();
            }
        }
    }
    end.into_iter().fold(0.0, f64::max)
}

fn hms(s: f64) -> String {
    let s = s.max(0.0) as u64;
    format!("{}h{:02}m{:02}s", s / 3600, s % 3600 / 60, s % 60)
}

/// Prints the plan of `p` (all its seeds) for `cores` cores; calibrates in `root`/plan-calibration.
pub fn print(p: &Pipeline, root: &Path, cores: &[usize]) -> Result<()> {
    let rates = calibrate(p, &root.join("plan-calibration"))?;
    let stages = p.stages();
    let mut jobs: Vec<Planned> = Vec::new();
    for &seed in &p.settings.seeds {
        let first = jobs.len();
        for stage in &stages {
            let (seconds, threads) = seconds(p, root, seed, stage, &rates)?;
            let needs = stage
                .needs
                .iter()
                .filter_map(|n| stages.iter().position(|s| &s.name == n).map(|i| first + i))
                .collect();
            let cores = threads + p.settings.actors as usize;
            jobs.push(Planned { seed, stage: stage.clone(), seconds, cores, needs });
        }
    }
    let needs: Vec<&[usize]> = jobs.iter().map(|j| j.needs.as_slice()).collect();
    let cost: Vec<f64> = jobs.iter().map(|j| j.seconds).collect();
    let (chain, next) = crate::pipeline::schedule::longest_chains(&needs, &cost);
    common::out!("stage | epochs | s per training epoch | s per validation | estimate per seed | cores")?;
    common::out!("---|---|---|---|---|---")?;
    let seed = p.settings.seeds[0];
    for j in jobs.iter().filter(|j| j.seed == seed) {
        let rate = rates[&j.stage.name];
        let epochs = p.stage_epochs(&j.stage);
        match j.stage.kind {
            StageKind::Profile | StageKind::HerfMean => {
                common::out!("{} | — | — | — | {} | {}", j.stage.name, hms(j.seconds), j.cores)?
            }
            _ => common::out!(
                "{} | {epochs} | {:.2} | {:.2} | {} | {}",
                j.stage.name,
                rate.train_epoch_s,
                rate.eval_s,
                hms(j.seconds),
                j.cores
            )?,
        }
    }
    let total: f64 = jobs.iter().map(|j| j.seconds * j.cores as f64).sum();
    common::out!()?;
    common::out!("{} seeds, {} stages, {:.1} core-hours in all", p.settings.seeds.len(), jobs.len(), total / 3600.0)?;
    let start = (0..jobs.len()).max_by(|&a, &b| chain[a].total_cmp(&chain[b])).unwrap_or(0);
    let mut path = vec![start];
    while let Some(n) = next[*path.last().expect("non-empty")] {
        path.push(n);
    }
    let names: Vec<String> = path.iter().map(|&i| jobs[i].stage.name.clone()).collect();
    common::out!("critical path (seed {}): {} = {}", jobs[start].seed, names.join(" → "), hms(chain[start]))?;
    for &c in cores {
        common::out!("makespan on {c} cores: {}", hms(makespan(&jobs, &chain, c)))?;
    }
    Ok(())
}
