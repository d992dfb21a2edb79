//! `DIR/report.md` of a pipeline: the thesis's tables from each stage's final validation
//! (`tables`), the statistics over seeds (`statistics`), the thesis's own per-seed values beside
//! ours (`thesis`), the CLAD paper's curves beside ours (`paper`), the agents' value functions
//! (`values`), SVG plots next to it (`plots`) and the skills as pictures (`pictures`). Stages not
//! (yet) run show as "—", so a report can be written at any time.
//!
//! Every headline is a validation return on the ORIGINAL discriminator (the sum over an episode
//! of max(log q(z|s'), −8) − log p(z) on each next observation s', mean over skills — how the
//! thesis's code validates), so DIAYN, retrained, curriculum and distilled-only agents are
//! compared on one scale, as in the thesis's Figures 12.4 and 12.5.

pub(crate) mod over_seeds;
mod paper;
mod pictures;
mod plots;
mod statistics;
mod tables;
mod thesis;
mod values;

pub(crate) use tables::{header, row};

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use serde_json::{Map, Value};

use crate::pipeline::{Pipeline, StageKind, seed_dir};
use common::stats::average;
pub use plots::{Series, band_note, svg};

type Row = Map<String, Value>;

/// The last value of `key` in a run's metrics.
fn last(rows: &[Row], key: &str) -> Option<f64> {
    rows.iter().rev().find_map(|r| r.get(key)?.as_f64())
}

/// (epoch, value) of every row that has `key`.
fn curve(rows: &[Row], key: &str) -> Vec<(f64, f64)> {
    rows.iter().filter_map(|r| Some((r.get("epoch")?.as_f64()?, r.get(key)?.as_f64()?))).collect()
}

/// The final numbers of one seed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeedResults {
    seed: u64,
    diayn: Option<f64>,
    /// How often DIAYN's discriminator names the executed skill on its final validation.
    diayn_accuracy: Option<f64>,
    retrained: Option<f64>,
    curriculum: Option<f64>,
    /// The distilled-only agent on the original discriminator, and on its own student.
    distilled_original: Option<f64>,
    distilled_score: Option<f64>,
    /// (width, validation accuracy, agreement with the teacher).
    students: Vec<(usize, Option<f64>, Option<f64>)>,
    finetune: Vec<Finetuned>,
    herf: Vec<Benchmarked>,
}

/// One fine-tuning stage: its skill's return when it was selected and before training
/// (`skill_scores.json`; none for a random initialisation) and its validations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Finetuned {
    agent: String,
    selection: Option<f64>,
    /// The selected skill on fresh validation episodes, before any update.
    fresh: Option<f64>,
    first: Option<f64>,
    /// The best validation after the first.
    best_later: Option<f64>,
    last: Option<f64>,
}

/// One HERF stage: the mean over its tasks of the selected skills' returns, the lowest
/// validation mean in the first 20 epochs (where the old code collapsed), the final mean and its
/// class means.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Benchmarked {
    agent: String,
    selection: Option<f64>,
    /// The selected skills on fresh validation episodes, before any update.
    fresh: Option<f64>,
    lowest_first_20: Option<f64>,
    last: Option<f64>,
    classes: BTreeMap<String, f64>,
    /// Each task's final validation return.
    tasks: BTreeMap<String, f64>,
}

/// From `DIR/skill_scores.json`, read once: the mean over tasks of each task's selected skill's
/// return at selection, and of the same skills validated again before training (`fresh`; none in
/// files written before it, or if a task lacks it).
pub fn skill_means(dir: &Path) -> (Option<f64>, Option<f64>) {
    let text = common::files::read_text(dir.join("skill_scores.json")).ok();
    match text.and_then(|t| serde_json::from_str::<Value>(&t).ok()) {
        Some(doc) => (selection_mean(&doc), fresh_mean(&doc)),
        None => (None, None),
    }
}

fn selection_mean(doc: &Value) -> Option<f64> {
    let (scores, assignment) = (doc.get("scores")?.as_array()?, doc.get("assignment")?.as_array()?);
    let picked: Vec<f64> = scores
        .iter()
        .zip(assignment)
        .map(|(row, a)| row.get(a.get("source")?.as_u64()? as usize)?.as_f64())
        .collect::<Option<_>>()?;
    average(picked)
}

fn fresh_mean(doc: &Value) -> Option<f64> {
    let fresh: Vec<f64> = doc.get("fresh")?.as_array()?.iter().map(Value::as_f64).collect::<Option<_>>()?;
    average(fresh)
}

/// Each HERF task's return in a run's validation row.
pub fn herf_tasks(row: &Row) -> BTreeMap<String, f64> {
    row.iter()
        .filter_map(|(key, v)| Some((key.strip_prefix(common::metrics::EVAL_HERF_PREFIX)?.to_string(), v.as_f64()?)))
        .collect()
}

/// HERF class means of a run's last validation.
pub fn herf_classes(row: &Row) -> BTreeMap<String, f64> {
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for (key, v) in row {
        let (Some(task), Some(v)) = (key.strip_prefix(common::metrics::EVAL_HERF_PREFIX), v.as_f64()) else { continue };
        if let Some(class) = common::sim::tasks::herf_class(task) {
            let e = sums.entry(class.to_string()).or_default();
            *e = (e.0 + v, e.1 + 1);
        }
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect()
}

/// Every stage's metrics of one seed, by stage name.
fn load_seed(root: &Path, seed: u64, pipeline: &Pipeline) -> Result<BTreeMap<String, Vec<Row>>> {
    let mut out = BTreeMap::new();
    for stage in pipeline.stages() {
        let rows = crate::tools::plot::read_metrics(&seed_dir(root, seed).join(&stage.name))?;
        out.insert(stage.name, rows);
    }
    Ok(out)
}

fn results(seed_dir: &Path, seed: u64, runs: &BTreeMap<String, Vec<Row>>, pipeline: &Pipeline) -> SeedResults {
    let rows = |name: &str| runs.get(name).map(Vec::as_slice).unwrap_or(&[]);
    let widths = &pipeline.distilled_widths();
    let s = &pipeline.settings;
    SeedResults {
        seed,
        diayn: last(rows(StageKind::Diayn.name()), common::metrics::EVAL_RETURN),
        diayn_accuracy: last(rows(StageKind::Diayn.name()), common::metrics::EVAL_DISC_ACCURACY),
        retrained: last(rows(StageKind::Retrain.name()), common::metrics::EVAL_RETURN),
        curriculum: last(rows(StageKind::Curriculum.name()), common::metrics::EVAL_ORIGINAL_RETURN),
        distilled_original: last(rows(StageKind::Distilled.name()), common::metrics::EVAL_ORIGINAL_RETURN),
        distilled_score: last(rows(StageKind::Distilled.name()), common::metrics::EVAL_RETURN),
        students: widths
            .iter()
            .map(|w| {
                let d = rows(StageKind::Distill.name());
                (
                    *w,
                    last(d, &common::metrics::eval_student(w, "accuracy")),
                    last(d, &common::metrics::eval_student(w, "agreement")),
                )
            })
            .collect(),
        finetune: s
            .finetune_agents
            .iter()
            .filter_map(|a| {
                let stage = StageKind::Finetune.of_agent(a);
                let evals: Vec<f64> =
                    rows(&stage).iter().filter_map(|m| m.get(common::metrics::EVAL_RETURN)?.as_f64()).collect();
                let (&first, later) = evals.split_first()?;
                let (selection, fresh) = skill_means(&seed_dir.join(&stage));
                Some(Finetuned {
                    agent: a.clone(),
                    selection,
                    fresh,
                    first: Some(first),
                    best_later: later.iter().copied().reduce(f64::max),
                    last: evals.last().copied(),
                })
            })
            .collect(),
        herf: s
            .herf_agents
            .iter()
            .filter_map(|a| {
                let stage = StageKind::Herf.of_agent(a);
                let r = rows(&stage);
                let row = r.iter().rev().find(|m| m.contains_key(common::metrics::EVAL_RETURN))?;
                let early =
                    curve(r, common::metrics::EVAL_RETURN).into_iter().filter(|&(e, _)| e <= 20.0).map(|(_, v)| v);
                let (selection, fresh) = skill_means(&seed_dir.join(&stage));
                Some(Benchmarked {
                    agent: a.clone(),
                    selection,
                    fresh,
                    lowest_first_20: early.reduce(f64::min),
                    last: row.get(common::metrics::EVAL_RETURN).and_then(Value::as_f64),
                    classes: herf_classes(row),
                    tasks: herf_tasks(row),
                })
            })
            .collect(),
    }
}

/// Writes `ROOT/report.md` and its plots; returns the report's path. A stop request (in a
/// pipeline, whose handlers are in place) ends it between its parts and between drawn skills,
/// before report.md is replaced: the previous report stays, and `launcher report` writes it anew.
pub fn write(root: &Path, pipeline: &Pipeline) -> Result<PathBuf> {
    let stop_point = || {
        crate::stop::check(
            || "the pipeline's report".to_string(),
            || {
                format!(
                    "the stages are kept; `launcher report {} --run-dir {}` writes it",
                    pipeline.path.display(),
                    root.display()
                )
            },
        )
    };
    stop_point()?;
    let seeds = &pipeline.settings.seeds;
    let runs: Vec<BTreeMap<String, Vec<Row>>> =
        seeds.iter().map(|&s| load_seed(root, s, pipeline)).collect::<Result<_>>()?;
    let per_seed: Vec<SeedResults> =
        seeds.iter().zip(&runs).map(|(&s, r)| results(&seed_dir(root, s), s, r, pipeline)).collect();
    let mut md = String::from("# Pipeline report\n\n");
    if let Some(note) = &pipeline.settings.note {
        for line in note.trim().lines() {
            let _ = writeln!(md, "> {}", line.trim());
        }
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "Config: `{}` · env {} · seeds {:?} · generated by `launcher pipeline`.\n",
        pipeline.path.display(),
        pipeline.base_config.env.kind.name(),
        seeds
    );
    md.push_str(&stage_table(seeds, &runs, pipeline));
    let c = &pipeline.base_config;
    let max_return = c.train.eval_max_steps as f64 * (c.diayn.num_skills as f64).ln();
    let notes = [finetune_start(root, pipeline, StageKind::Finetune), finetune_start(root, pipeline, StageKind::Herf)];
    md.push_str(&tables::tables(&per_seed, max_return, 1.0 / c.diayn.num_skills as f64, &notes));
    md.push_str(&statistics::section(&per_seed));
    md.push_str(&thesis::section(c.env.kind, seeds, &runs));
    md.push_str(&paper::section(c.env.kind, seeds, &runs));
    md.push_str(&values::table(seeds, &runs, pipeline));
    md.push_str("## Plots\n\n");
    stop_point()?;
    let mut figures = plots::plots(root, seeds, &runs, pipeline)?;
    figures.extend(values::plot(root, seeds, &runs, pipeline)?);
    figures.extend(herf_profile_plot(root, &per_seed)?);
    for (file, caption) in figures {
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({file})\n");
    }
    stop_point()?;
    let pictures = pictures::skill_pictures(root, pipeline);
    stop_point()?; // a cut drawing ends as the report's stop, not the picture's
    md.push_str(&pictures?);
    let path = root.join("report.md");
    common::files::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

/// HERF's performance profiles (rliable's run-score distributions) as `herf_profile.svg`, if any
/// HERF stage has finished: (file, caption).
fn herf_profile_plot(root: &Path, per_seed: &[SeedResults]) -> Result<Option<(String, String)>> {
    let profiles = statistics::herf_profiles(per_seed, 60);
    let file = "herf_profile.svg";
    let panel = ("fraction of task-runs with final return above τ".to_string(), profiles);
    if !plots::svg_bands(&root.join(file), "HERF: performance profiles", "τ (final return)", &[panel])? {
        let _ = std::fs::remove_file(root.join(file));
        return Ok(None);
    }
    let caption = "HERF performance profiles over its tasks × seeds (line: the fraction; band: its 95 % stratified-bootstrap interval)";
    Ok(Some((file.to_string(), caption.to_string())))
}

/// How the stages of `kind` (finetune or herf) start, from the first one's config, for the
/// table headings.
fn finetune_start(root: &Path, pipeline: &Pipeline, kind: StageKind) -> String {
    let stage = pipeline.stages().into_iter().find(|s| s.kind == kind);
    let Some(config) = stage.and_then(|st| pipeline.stage_config(root, pipeline.settings.seeds[0], &st).ok()) else {
        return String::new();
    };
    let Some(settings) = config.mode.fine_tuning() else { return String::new() };
    let mut critics = String::from(if settings.load_critics { "Q/V loaded with the policy" } else { "fresh Q/V" });
    if settings.critic_warmup_epochs > 0 {
        critics += &format!(", the policy held for {} epochs", settings.critic_warmup_epochs);
    }
    let alpha = match config.sac.alpha {
        common::config::Alpha::Fixed(a) => format!("α = {a}"),
        common::config::Alpha::Auto => "α learned".to_string(),
    };
    let apart = kind == StageKind::Herf && pipeline.settings.herf_training == crate::pipeline::HerfTraining::Apart;
    format!("{critics}, {alpha}{}", if apart { ", each task trained apart" } else { "" })
}

/// Which stages ran, for how long.
fn stage_table(seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>], pipeline: &Pipeline) -> String {
    let mut out =
        String::from("## Stages\n\n| seed | stage | epochs | env steps | wall (min) |\n|---|---|---|---|---|\n");
    for (&seed, seed_runs) in seeds.iter().zip(runs) {
        // HERF's tasks trained apart show as their mean (its stage).
        for stage in pipeline.stages().iter().filter(|s| s.kind != StageKind::Profile && s.task.is_none()) {
            let Some(lastrow) = seed_runs.get(&stage.name).and_then(|rows| rows.last()) else { continue };
            let get = |k: &str| lastrow.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
            let _ = writeln!(
                out,
                "| {seed} | {} | {} | {} | {:.1} |",
                stage.name,
                get("epoch"),
                get("env_steps"),
                get(common::metrics::WALL_S) / 60.0
            );
        }
    }
    out.push('\n');
    out
}

/// `launcher report`: rewrite a pipeline's report.md and plots from what its stages have written
/// so far.
#[derive(clap::Args)]
pub struct ReportArgs {
    config: PathBuf,
    /// Report these seeds instead of pipeline.seeds, e.g. --seeds 0 (as the pipeline ran).
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    #[arg(long)]
    run_dir: Option<PathBuf>,
}

impl ReportArgs {
    pub fn run(self) -> Result<()> {
        let p = Pipeline::load(&self.config, self.seeds)?;
        let root = self.run_dir.unwrap_or_else(|| Pipeline::default_dir(&self.config));
        anyhow::ensure!(root.is_dir(), "{}: no such pipeline directory", root.display());
        p.check_recorded(&root)?;
        common::out!("{}", write(&root, &p)?.display())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_is_the_mean_of_each_tasks_source_skill() {
        let dir = std::env::temp_dir().join(format!("report-selection-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let doc = r#"{"tasks": ["a", "b"], "scores": [[1.0, 5.0, 2.0], [4.0, 0.5, 9.0]],
            "assignment": [{"task": "a", "skill": 1, "source": 1}, {"task": "b", "skill": 0, "source": 1}]}"#;
        std::fs::write(dir.join("skill_scores.json"), doc).unwrap();
        // Task b trains a clone of skill 1 in slot 0: its selection value is skill 1's 0.5.
        assert_eq!(skill_means(&dir).0, Some((5.0 + 0.5) / 2.0));
        assert_eq!(skill_means(&dir).1, None, "written before the fresh validation existed");
        let with_fresh = doc.replace(r#""tasks""#, r#""fresh": [3.0, -1.0], "tasks""#);
        std::fs::write(dir.join("skill_scores.json"), with_fresh).unwrap();
        assert_eq!(skill_means(&dir), (Some((5.0 + 0.5) / 2.0), Some(1.0)));
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(skill_means(&dir).0, None);
    }

    #[test]
    fn herf_classes_average_their_tasks() {
        let row: Row = serde_json::from_str(
            r#"{"eval/herf/run+2": 1.0, "eval/herf/run+4": 3.0, "eval/herf/hop-60": -1.0, "eval/return": 9}"#,
        )
        .unwrap();
        let c = herf_classes(&row);
        assert_eq!(c, BTreeMap::from([("run forward".to_string(), 2.0), ("hop".to_string(), -1.0)]));
    }
}
