//! `DIR/report.md` of a pipeline: the thesis's tables from each stage's final validation, and
//! SVG plots next to it. Stages not (yet) run show as "—", so a report can be written at any time.
//!
//! Every headline is a validation return on the ORIGINAL discriminator (the sum over an episode
//! of max(log q(z|s'), −8) − log p(z) on each next observation s', mean over skills — how the
//! thesis's code validates), so DIAYN, retrained, curriculum and distilled-only agents are
//! compared on one scale, as in the thesis's Figures 12.4 and 12.5.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;
use serde_json::{Map, Value};

use crate::pipeline::{Pipeline, StageKind, seed_dir};
use crate::render;

type Row = Map<String, Value>;

/// The per-epoch metrics of a run directory (none if it has not written any).
pub fn read_metrics(dir: &Path) -> Result<Vec<Row>> {
    let path = dir.join(learner::run::METRICS_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(Vec::new()) };
    crate::plot::parse_metrics(&text, &path)
}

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
    pub seed: u64,
    pub diayn: Option<f64>,
    /// How often DIAYN's discriminator names the executed skill on its final validation.
    pub diayn_accuracy: Option<f64>,
    pub retrained: Option<f64>,
    pub curriculum: Option<f64>,
    /// The distilled-only agent on the original discriminator, and on its own student.
    pub distilled_original: Option<f64>,
    pub distilled_score: Option<f64>,
    /// (width, validation accuracy, agreement with the teacher).
    pub students: Vec<(usize, Option<f64>, Option<f64>)>,
    pub finetune: Vec<Finetuned>,
    pub herf: Vec<Benchmarked>,
}

/// One fine-tuning stage: its skill's return when it was selected (`skill_scores.json`; none for
/// a random initialisation) and its validations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Finetuned {
    pub agent: String,
    pub selection: Option<f64>,
    pub first: Option<f64>,
    /// The best validation after the first.
    pub best_later: Option<f64>,
    pub last: Option<f64>,
}

/// One HERF stage: the mean over its tasks of the selected skills' returns, the lowest
/// validation mean in the first 20 epochs (where the old code collapsed), the final mean and its
/// class means.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Benchmarked {
    pub agent: String,
    pub selection: Option<f64>,
    pub lowest_first_20: Option<f64>,
    pub last: Option<f64>,
    pub classes: BTreeMap<String, f64>,
}

/// The mean over tasks of each task's selected skill's return, from `DIR/skill_scores.json`.
pub fn selection_mean(dir: &Path) -> Option<f64> {
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("skill_scores.json")).ok()?).ok()?;
    let (scores, assignment) = (doc.get("scores")?.as_array()?, doc.get("assignment")?.as_array()?);
    let picked: Vec<f64> = scores
        .iter()
        .zip(assignment)
        .map(|(row, a)| row.get(a.get("source")?.as_u64()? as usize)?.as_f64())
        .collect::<Option<_>>()?;
    mean(picked.into_iter().map(Some))
}

/// The thesis's % increase, 100·(to − from)/|from|; "n/m" (not meaningful) when |from| is below
/// 1 % of the largest possible return, where any difference becomes thousands of percent.
fn increase(from: Option<f64>, to: Option<f64>, max_return: f64) -> String {
    match (from, to) {
        (Some(a), Some(_)) if a.abs() < 0.01 * max_return => "n/m".into(),
        (Some(a), Some(b)) => format!("{:+.1} %", 100.0 * (b - a) / a.abs()),
        _ => "—".into(),
    }
}

/// The difference as a share of the largest possible return (T·ln S: log q = 0 at every step).
fn gain(from: Option<f64>, to: Option<f64>, max_return: f64) -> String {
    match (from, to) {
        (Some(a), Some(b)) => format!("{:+.1} %", 100.0 * (b - a) / max_return),
        _ => "—".into(),
    }
}

/// The "increase | gain" cells of a comparison row.
fn comparison(from: Option<f64>, to: Option<f64>, max_return: f64) -> String {
    format!("{} | {}", increase(from, to, max_return), gain(from, to, max_return))
}

fn cell(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.1}"))
}

fn mean(vals: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = vals.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// HERF class means of a run's last validation.
pub fn herf_classes(row: &Row) -> BTreeMap<String, f64> {
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for (key, v) in row {
        let (Some(task), Some(v)) = (key.strip_prefix(common::metrics::EVAL_HERF_PREFIX), v.as_f64()) else { continue };
        if let Some(class) = common::tasks::herf_class(task) {
            let e = sums.entry(class.to_string()).or_default();
            *e = (e.0 + v, e.1 + 1);
        }
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect()
}

/// The report's tables (markdown) from the seeds' final numbers; `max_return` is the largest
/// possible validation return on a discriminator (episode length × ln(number of skills)).
/// `starts` says how the fine-tuning and the HERF agents started ("fresh Q/V, α = 1").
pub fn tables(seeds: &[SeedResults], max_return: f64, chance: f64, starts: &[String; 2]) -> String {
    let mut out = String::new();
    let avg = |f: &dyn Fn(&SeedResults) -> Option<f64>| mean(seeds.iter().map(f));
    let frac = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:.3}"));
    out.push_str("## DIAYN's discriminator on its validation rollouts\n\n");
    let _ = writeln!(out, "How often q(z|s') ranks the executed skill first (chance: {:.3}).\n", chance);
    out.push_str("| seed | accuracy |\n|---|---|\n");
    for s in seeds {
        let _ = writeln!(out, "| {} | {} |", s.seed, frac(s.diayn_accuracy));
    }
    out.push('\n');
    out.push_str("## Retraining on the original discriminator (thesis Fig. 12.4 / 12.7)\n\n");
    let _ = writeln!(out, "Largest possible return: {max_return:.1}.\n");
    out.push_str("| seed | DIAYN | discriminator-retrained | curriculum | increase (curriculum vs retrained) | gain (% of largest) |\n");
    out.push_str("|---|---|---|---|---|---|\n");
    for s in seeds {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            s.seed,
            cell(s.diayn),
            cell(s.retrained),
            cell(s.curriculum),
            comparison(s.retrained, s.curriculum, max_return)
        );
    }
    let (r, c) = (avg(&|s| s.retrained), avg(&|s| s.curriculum));
    let _ = writeln!(
        out,
        "| mean | {} | {} | {} | {} |\n",
        cell(avg(&|s| s.diayn)),
        cell(r),
        cell(c),
        comparison(r, c, max_return)
    );
    out.push_str("## Distilled-only vs curriculum (thesis Fig. 12.5)\n\n");
    out.push_str("| seed | distilled only (original disc.) | curriculum (original disc.) | increase | gain (% of largest) | distilled score (own student) |\n");
    out.push_str("|---|---|---|---|---|---|\n");
    for s in seeds {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            s.seed,
            cell(s.distilled_original),
            cell(s.curriculum),
            comparison(s.distilled_original, s.curriculum, max_return),
            cell(s.distilled_score)
        );
    }
    out.push('\n');
    out.push_str("## Distillation: students on the DIAYN policy's validation rollouts\n\n");
    out.push_str("| seed | width | accuracy (executed skill) | agreement with teacher |\n|---|---|---|---|\n");
    for s in seeds {
        for (w, acc, agree) in &s.students {
            let _ = writeln!(out, "| {} | {w} | {} | {} |", s.seed, frac(*acc), frac(*agree));
        }
    }
    out.push('\n');
    if seeds.iter().any(|s| !s.finetune.is_empty()) {
        let _ = writeln!(out, "## Fine-tuning on the task (best skill; {})\n", starts[0]);
        out.push_str("| seed | pre-trained agent | at selection | first validation | best later validation | final validation |\n|---|---|---|---|---|---|\n");
        for s in seeds {
            for f in &s.finetune {
                let cells = [f.selection, f.first, f.best_later, f.last].map(cell);
                let _ = writeln!(out, "| {} | {} | {} |", s.seed, f.agent, cells.join(" | "));
            }
        }
        out.push('\n');
    }
    if seeds.iter().any(|s| !s.herf.is_empty()) {
        let _ = writeln!(out, "## HERF: mean return over the 25 tasks ({})\n", starts[1]);
        out.push_str("| seed | agent | at selection | lowest in epochs 1-20 | final |\n|---|---|---|---|---|\n");
        for s in seeds {
            for h in &s.herf {
                let cells = [h.selection, h.lowest_first_20, h.last].map(cell);
                let _ = writeln!(out, "| {} | {} | {} |", s.seed, h.agent, cells.join(" | "));
            }
        }
        out.push('\n');
        let classes: Vec<String> = {
            let mut c: Vec<String> =
                seeds.iter().flat_map(|s| s.herf.iter().flat_map(|h| h.classes.keys().cloned())).collect();
            c.sort();
            c.dedup();
            c
        };
        out.push_str("## HERF: final mean return per task class\n\n");
        let _ = writeln!(out, "| seed | agent | {} |", classes.join(" | "));
        let _ = writeln!(out, "|---|---|{}", "---|".repeat(classes.len()));
        for s in seeds {
            for h in &s.herf {
                let vals: Vec<String> = classes.iter().map(|c| cell(h.classes.get(c).copied())).collect();
                let _ = writeln!(out, "| {} | {} | {} |", s.seed, h.agent, vals.join(" | "));
            }
        }
        out.push('\n');
    }
    out
}

/// Every stage's metrics of one seed, by stage name.
fn load_seed(root: &Path, seed: u64, pipeline: &Pipeline) -> Result<BTreeMap<String, Vec<Row>>> {
    let mut out = BTreeMap::new();
    for stage in pipeline.stages() {
        let rows = read_metrics(&seed_dir(root, seed).join(&stage.name))?;
        out.insert(stage.name, rows);
    }
    Ok(out)
}

fn results(seed_dir: &Path, seed: u64, runs: &BTreeMap<String, Vec<Row>>, pipeline: &Pipeline) -> SeedResults {
    let rows = |name: &str| runs.get(name).map(Vec::as_slice).unwrap_or(&[]);
    let widths = &pipeline.base_config.distill.widths;
    let s = &pipeline.settings;
    SeedResults {
        seed,
        diayn: last(rows("diayn"), common::metrics::EVAL_RETURN),
        diayn_accuracy: last(rows("diayn"), common::metrics::EVAL_DISC_ACCURACY),
        retrained: last(rows("retrain"), common::metrics::EVAL_RETURN),
        curriculum: last(rows("curriculum"), common::metrics::EVAL_ORIGINAL_RETURN),
        distilled_original: last(rows("distilled"), common::metrics::EVAL_ORIGINAL_RETURN),
        distilled_score: last(rows("distilled"), common::metrics::EVAL_RETURN),
        students: widths
            .iter()
            .map(|w| {
                let d = rows("distill");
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
                let stage = format!("finetune_{a}");
                let evals: Vec<f64> =
                    rows(&stage).iter().filter_map(|m| m.get(common::metrics::EVAL_RETURN)?.as_f64()).collect();
                let (&first, later) = evals.split_first()?;
                Some(Finetuned {
                    agent: a.clone(),
                    selection: selection_mean(&seed_dir.join(&stage)),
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
                let stage = format!("herf_{a}");
                let r = rows(&stage);
                let row = r.iter().rev().find(|m| m.contains_key(common::metrics::EVAL_RETURN))?;
                let early =
                    curve(r, common::metrics::EVAL_RETURN).into_iter().filter(|&(e, _)| e <= 20.0).map(|(_, v)| v);
                Some(Benchmarked {
                    agent: a.clone(),
                    selection: selection_mean(&seed_dir.join(&stage)),
                    lowest_first_20: early.reduce(f64::min),
                    last: row.get(common::metrics::EVAL_RETURN).and_then(Value::as_f64),
                    classes: herf_classes(row),
                })
            })
            .collect(),
    }
}

/// Writes `ROOT/report.md` and its plots; returns the report's path.
pub fn write(root: &Path, pipeline: &Pipeline) -> Result<PathBuf> {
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
    md.push_str(&tables(&per_seed, max_return, 1.0 / c.diayn.num_skills as f64, &notes));
    md.push_str("## Plots\n\n");
    for (file, caption) in plots(root, seeds, &runs, pipeline)? {
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({file})\n");
    }
    md.push_str(&skill_pictures(root, pipeline));
    let path = root.join("report.md");
    common::checkpoint::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

const RETRAINED: &str = "retrained agent (rewarded by the frozen DIAYN discriminator)";

/// Where the report's skill pictures go, under the pipeline's root.
const PICTURES_DIR: &str = "pictures";

/// The skills as pictures (thesis Fig. 12.1): a contact sheet of every skill of the first seed's
/// DIAYN, retrained and curriculum agents, and the fine-tuned agents' trained skill, each drawn
/// from its final checkpoint by `render` (kept until the checkpoint changes). A machine that
/// cannot render gets the reason instead of pictures; the report never fails on them.
fn skill_pictures(root: &Path, pipeline: &Pipeline) -> String {
    let seed = pipeline.settings.seeds[0];
    let dir = seed_dir(root, seed);
    let mut md = format!(
        "## Skills (seed {seed})\n\nEach tile is one skill's deterministic validation episode (the action the agent's \
         critic values most), frames from its first to its last step left to right, the camera following the torso; \
         the skill's number in the corner.\n\n"
    );
    let mut drawn = 0;
    let mut sheets: Vec<(String, String, Vec<u32>)> =
        [("diayn", "DIAYN agent"), ("retrain", RETRAINED), ("curriculum", "curriculum agent")]
            .iter()
            .map(|(stage, label)| (stage.to_string(), format!("Skills of the {label}"), Vec::new()))
            .collect();
    for agent in &pipeline.settings.finetune_agents {
        let stage = format!("finetune_{agent}");
        let skill = render::load_agent(&dir.join(&stage))
            .ok()
            .and_then(|(c, _)| c.finetune.assignment.first().map(|a| a.skill));
        if let Some(z) = skill {
            let task = &pipeline.settings.finetune_task;
            sheets.push((stage, format!("The {agent} agent fine-tuned on task {task}: its skill {z}"), vec![z]));
        }
    }
    for (stage, caption, skills) in sheets {
        let run = dir.join(&stage);
        let summary = std::fs::read_to_string(run.join(learner::run::SUMMARY_FILE)).ok();
        let status = summary.and_then(|t| serde_json::from_str::<Value>(&t).ok()).map(|v| v["status"].clone());
        let finished = status.is_some_and(|s| s == "finished");
        if !finished {
            continue;
        }
        let file = format!("{PICTURES_DIR}/{stage}_seed{seed}/sheet.png");
        let (sheet, out) = (root.join(&file), root.join(PICTURES_DIR).join(format!("{stage}_seed{seed}")));
        let checkpoint = run.join(learner::run::CHECKPOINT_FILE);
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        if modified(&sheet).is_none() || modified(&sheet) < modified(&checkpoint) {
            let one = skills.len() == 1;
            let spec = render::RenderSpec {
                skills,
                width: if one { 240 } else { 160 },
                height: if one { 180 } else { 120 },
                gif_every: 0,
                tile_frames: if one { 6 } else { 3 },
                sheet_columns: 5,
                ..Default::default()
            };
            if let Err(e) = render::render(&run, &spec, &out) {
                let _ = writeln!(md, "Skill pictures not drawn: {e:#}\n");
                return md;
            }
        }
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({file})\n");
        drawn += 1;
    }
    if drawn == 0 {
        md.push_str("No finished agent stage to draw yet.\n");
    }
    md
}

/// How the stages of `kind` (finetune or herf) start, from the first one's config, for the
/// table headings.
fn finetune_start(root: &Path, pipeline: &Pipeline, kind: StageKind) -> String {
    let stage = pipeline.stages().into_iter().find(|s| s.kind == kind);
    let Some(config) = stage.and_then(|st| pipeline.stage_config(root, pipeline.settings.seeds[0], &st).ok()) else {
        return String::new();
    };
    let critics = if config.finetune.load_critics { "Q/V loaded with the policy" } else { "fresh Q/V" };
    match config.sac.alpha {
        common::config::Alpha::Fixed(a) => format!("{critics}, α = {a}"),
        common::config::Alpha::Auto => format!("{critics}, α learned"),
    }
}

/// Which stages ran, for how long.
fn stage_table(seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>], pipeline: &Pipeline) -> String {
    let mut out =
        String::from("## Stages\n\n| seed | stage | epochs | env steps | wall (min) |\n|---|---|---|---|---|\n");
    for (&seed, seed_runs) in seeds.iter().zip(runs) {
        for stage in pipeline.stages().iter().filter(|s| s.kind.runs()) {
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

/// One labelled quantity over seeds: a curve per seed.
pub struct Series {
    pub label: String,
    pub per_seed: Vec<Vec<(f64, f64)>>,
}

/// (x, mean, min, max) over seeds at each x.
type Envelope = Vec<(f64, f64, f64, f64)>;

/// Mean over seeds at each x every seed has (x rounded to an integer: epochs, percent), with the
/// min and max.
fn envelope(per_seed: &[Vec<(f64, f64)>]) -> Envelope {
    let mut at: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
    for c in per_seed.iter().filter(|c| !c.is_empty()) {
        for &(x, y) in c {
            at.entry(x.round() as i64).or_default().push(y);
        }
    }
    let n = per_seed.iter().filter(|c| !c.is_empty()).count();
    at.into_iter()
        .filter(|(_, ys)| ys.len() == n)
        .map(|(x, ys)| {
            let m = ys.iter().sum::<f64>() / ys.len() as f64;
            let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (x as f64, m, lo, hi)
        })
        .collect()
}

/// A panel of mean lines with shaded min/max envelopes; returns false if there was nothing to draw.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_desc: &str,
    series: &[Series],
) -> Result<bool>
where
    DB::ErrorType: 'static,
{
    let env: Vec<(String, Envelope)> =
        series.iter().map(|s| (s.label.clone(), envelope(&s.per_seed))).filter(|(_, e)| !e.is_empty()).collect();
    if env.is_empty() {
        return Ok(false);
    }
    let pts = env.iter().flat_map(|(_, e)| e.iter());
    let (x0, x1, y0, y1) = pts.fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0), a.2.min(p.2), a.3.max(p.3))
    });
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .caption(title, ("sans-serif", 16))
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    chart.configure_mesh().x_desc(x_desc).draw().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    for (i, (label, e)) in env.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64)> = e.iter().map(|p| (p.0, p.3)).chain(e.iter().rev().map(|p| (p.0, p.2))).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, color.mix(0.15).filled())))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let line = chart
            .draw_series(LineSeries::new(e.iter().map(|p| (p.0, p.1)), color.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        if !label.is_empty() {
            line.label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    // Unlabelled series (one per skill) get no legend.
    if env.iter().any(|(label, _)| !label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(true)
}

/// Draws `panels` (title, series) into one SVG, one panel per row; returns whether any was drawn.
pub fn svg(path: &Path, title: &str, x_desc: &str, panels: &[(String, Vec<Series>)]) -> Result<bool> {
    let root = SVGBackend::new(path, (900, 40 + 320 * panels.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let mut any = false;
    for (area, (t, series)) in root.split_evenly((panels.len().max(1), 1)).iter().zip(panels) {
        any |= draw_panel(area, t, x_desc, series)?;
    }
    root.present().with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(any)
}

/// Every plot of the report that has data: (file name, caption).
fn plots(
    root: &Path,
    seeds: &[u64],
    runs: &[BTreeMap<String, Vec<Row>>],
    pipeline: &Pipeline,
) -> Result<Vec<(String, String)>> {
    let curves = |stage: &str, key: &str| -> Vec<Vec<(f64, f64)>> {
        runs.iter().map(|r| r.get(stage).map(|rows| curve(rows, key)).unwrap_or_default()).collect()
    };
    let series = |label: &str, stage: &str, key: &str| Series { label: label.into(), per_seed: curves(stage, key) };
    let seeds_note = format!("seeds {seeds:?}; line = mean, band = min..max over seeds");
    let mut out = Vec::new();
    let mut emit =
        |file: &str, caption: String, title: &str, x: &str, panels: Vec<(String, Vec<Series>)>| -> Result<()> {
            let path = root.join(file);
            if svg(&path, title, x, &panels)? {
                out.push((file.to_string(), caption));
            } else {
                let _ = std::fs::remove_file(&path);
            }
            Ok(())
        };
    emit(
        "validation.svg",
        format!("Validation return on the original discriminator (Fig. 12.3/12.6), {seeds_note}"),
        "validation return on the original discriminator",
        "epoch",
        vec![
            (
                "sum of max(log q(z|s'), -8) - log p(z), mean over skills".into(),
                vec![
                    series("DIAYN", "diayn", common::metrics::EVAL_RETURN),
                    series("retrained", "retrain", common::metrics::EVAL_RETURN),
                    series("curriculum", "curriculum", common::metrics::EVAL_ORIGINAL_RETURN),
                    series("distilled only", "distilled", common::metrics::EVAL_ORIGINAL_RETURN),
                ],
            ),
            (
                "on the discriminator that shapes the reward (curriculum: the current stage)".into(),
                vec![
                    series("curriculum", "curriculum", common::metrics::EVAL_RETURN),
                    series("distilled only", "distilled", common::metrics::EVAL_RETURN),
                ],
            ),
        ],
    )?;
    let widths = &pipeline.base_config.distill.widths;
    emit(
        "distill.svg",
        format!("Distillation: student accuracy and agreement with the teacher, {seeds_note}"),
        "distillation",
        "epoch",
        vec![
            (
                "validation accuracy".into(),
                widths
                    .iter()
                    .map(|w| series(&format!("w{w}"), "distill", &common::metrics::eval_student(w, "accuracy")))
                    .collect(),
            ),
            (
                "validation agreement with the teacher".into(),
                widths
                    .iter()
                    .map(|w| series(&format!("w{w}"), "distill", &common::metrics::eval_student(w, "agreement")))
                    .collect(),
            ),
        ],
    )?;
    // Per-skill reward over epochs (Fig. 12.1), first seed: one curve per skill.
    let per_skill = |stage: &str, key: &str| -> Vec<Series> {
        let rows = runs.first().and_then(|r| r.get(stage)).map(Vec::as_slice).unwrap_or(&[]);
        let skills = rows.iter().rev().find_map(|m| m.get(key)?.as_array().map(Vec::len)).unwrap_or(0);
        (0..skills)
            .map(|z| Series {
                label: String::new(),
                per_seed: vec![
                    rows.iter()
                        .filter_map(|m| Some((m.get("epoch")?.as_f64()?, m.get(key)?.as_array()?.get(z)?.as_f64()?)))
                        .collect(),
                ],
            })
            .collect()
    };
    emit(
        "skills.svg",
        format!(
            "Per-skill validation return on the original discriminator (Fig. 12.1), seed {}, one line per skill",
            seeds[0]
        ),
        "per-skill validation return on the original discriminator",
        "epoch",
        vec![
            ("DIAYN".into(), per_skill("diayn", common::metrics::EVAL_DISC_RETURN_PER_SKILL)),
            ("retrained".into(), per_skill("retrain", common::metrics::EVAL_DISC_RETURN_PER_SKILL)),
            ("curriculum".into(), per_skill("curriculum", common::metrics::EVAL_ORIGINAL_RETURN_PER_SKILL)),
        ],
    )?;
    let profile_path = seed_dir(root, seeds[0]).join("profile").join(learner::profile::CSV_FILE);
    if let Ok(text) = std::fs::read_to_string(&profile_path) {
        let p = learner::profile::Profile::from_csv(&text, &profile_path)?;
        let band = |k: usize, sign: f64| -> Vec<(f64, f64)> {
            p.distance.iter().zip(&p.mean[k]).zip(&p.std[k]).map(|((d, m), s)| (*d, m + sign * s)).collect()
        };
        // Mean ± std as the envelope: three "seeds" (mean−std, mean, mean+std) give the band.
        let series: Vec<Series> = (0..p.names.len())
            .map(|k| Series { label: p.names[k].clone(), per_seed: vec![band(k, -1.0), band(k, 0.0), band(k, 1.0)] })
            .collect();
        emit(
            "profile.svg",
            format!(
                "Reward profiles (Fig. 12.2), seed {}: mean ± std over {} lines",
                seeds[0], pipeline.settings.profile.pairs
            ),
            "reward along lines from random initial states to high-reward states",
            "% of the distance to the goal left",
            vec![("clamp(log q(z_goal|x), -8) - log p(z)".into(), series)],
        )?;
    }
    let s = &pipeline.settings;
    emit(
        "finetune.svg",
        format!("Fine-tuning on task {} by pre-trained agent, {seeds_note}", s.finetune_task),
        "fine-tuning",
        "epoch",
        vec![(
            format!("validation return on {}", s.finetune_task),
            s.finetune_agents
                .iter()
                .map(|a| series(a, &format!("finetune_{a}"), common::metrics::EVAL_RETURN))
                .collect(),
        )],
    )?;
    let classes = ["run forward", "run backward", "flip forward", "flip backward", "stand", "hop"];
    let herf_class_curve = |stage: &str, class: &str| -> Vec<Vec<(f64, f64)>> {
        runs.iter()
            .map(|r| {
                r.get(stage)
                    .map(|rows| {
                        rows.iter()
                            .filter(|m| m.contains_key(common::metrics::EVAL_RETURN))
                            .filter_map(|m| Some((m.get("epoch")?.as_f64()?, *herf_classes(m).get(class)?)))
                            .collect()
                    })
                    .unwrap_or_default()
            })
            .collect()
    };
    emit(
        "herf.svg",
        format!("HERF benchmark per task class (Fig. 12.8-12.14), {seeds_note}"),
        "HERF: mean validation return of the class's tasks",
        "epoch",
        classes
            .iter()
            .map(|c| {
                let series = s
                    .herf_agents
                    .iter()
                    .map(|a| Series { label: a.clone(), per_seed: herf_class_curve(&format!("herf_{a}"), c) });
                (c.to_string(), series.collect())
            })
            .collect(),
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_from_fixed_numbers() {
        let seeds = [
            SeedResults {
                seed: 0,
                diayn: Some(3806.0),
                diayn_accuracy: Some(0.4),
                retrained: Some(2000.0),
                curriculum: Some(2500.0),
                distilled_original: Some(1000.0),
                distilled_score: Some(150.0),
                students: vec![(20, Some(0.5), Some(0.625))],
                finetune: vec![Finetuned {
                    agent: "retrain".into(),
                    selection: Some(-3.0),
                    first: Some(-10.0),
                    best_later: Some(150.0),
                    last: Some(120.0),
                }],
                herf: vec![Benchmarked {
                    agent: "diayn".into(),
                    selection: Some(40.0),
                    lowest_first_20: Some(20.5),
                    last: Some(7.3),
                    classes: BTreeMap::from([("hop".into(), 7.3)]),
                }],
            },
            SeedResults {
                seed: 1,
                diayn: Some(3000.0),
                retrained: Some(-500.0),
                curriculum: Some(500.0),
                distilled_original: Some(10.0),
                ..Default::default()
            },
            SeedResults { seed: 2, ..Default::default() },
        ];
        let t =
            tables(&seeds, 5000.0, 0.02, &["fresh Q/V, α = 1".into(), "Q/V loaded with the policy, α learned".into()]);
        assert!(t.contains("| 0 | 3806.0 | 2000.0 | 2500.0 | +25.0 % | +10.0 % |\n"), "{t}");
        assert!(t.contains("| 1 | 3000.0 | -500.0 | 500.0 | +200.0 % | +20.0 % |\n"), "{t}");
        assert!(t.contains("| mean | 3403.0 | 750.0 | 1500.0 | +100.0 % | +15.0 % |\n"), "{t}");
        assert!(t.contains("| 0 | 1000.0 | 2500.0 | +150.0 % | +30.0 % | 150.0 |\n"), "{t}");
        // |10| is below 1 % of 5000: the thesis's ratio would be meaningless.
        assert!(t.contains("| 1 | 10.0 | 500.0 | n/m | +9.8 % | — |\n"), "{t}");
        assert!(t.contains("| 2 | — | — | — | — | — |\n"), "{t}");
        assert!(t.contains("| 0 | 20 | 0.500 | 0.625 |\n"), "{t}");
        assert!(t.contains("(chance: 0.020).\n\n| seed | accuracy |\n|---|---|\n| 0 | 0.400 |\n| 1 | — |\n"), "{t}");
        assert!(t.contains("## Fine-tuning on the task (best skill; fresh Q/V, α = 1)\n"), "{t}");
        assert!(t.contains("| 0 | retrain | -3.0 | -10.0 | 150.0 | 120.0 |\n"), "{t}");
        assert!(t.contains("## HERF: mean return over the 25 tasks (Q/V loaded with the policy, α learned)\n"), "{t}");
        assert!(t.contains("| 0 | diayn | 40.0 | 20.5 | 7.3 |\n"), "{t}");
        assert!(t.contains("| seed | agent | hop |\n|---|---|---|\n| 0 | diayn | 7.3 |\n"), "{t}");
    }

    #[test]
    fn selection_is_the_mean_of_each_tasks_source_skill() {
        let dir = std::env::temp_dir().join(format!("report-selection-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let doc = r#"{"tasks": ["a", "b"], "scores": [[1.0, 5.0, 2.0], [4.0, 0.5, 9.0]],
            "assignment": [{"task": "a", "skill": 1, "source": 1}, {"task": "b", "skill": 0, "source": 1}]}"#;
        std::fs::write(dir.join("skill_scores.json"), doc).unwrap();
        // Task b trains a clone of skill 1 in slot 0: its selection value is skill 1's 0.5.
        assert_eq!(selection_mean(&dir), Some((5.0 + 0.5) / 2.0));
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(selection_mean(&dir), None);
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

    #[test]
    fn envelopes_keep_the_epochs_every_seed_has() {
        let e = envelope(&[vec![(1.0, 2.0), (2.0, 4.0)], vec![(1.0, 6.0)], vec![]]);
        assert_eq!(e, [(1.0, 4.0, 2.0, 6.0)]);
    }
}
