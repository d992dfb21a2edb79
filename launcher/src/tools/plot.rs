//! `launcher plot RUN_DIR... --out FILE.svg`: curves of per-epoch metrics against env steps, one
//! panel per metric, one line per run, with each run's seed and wall-clock in the legend.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use serde_json::Value;

struct Run {
    label: String,
    rows: Vec<serde_json::Map<String, Value>>,
}

/// The per-epoch metrics of a run directory (none if it has not written any).
pub fn read_metrics(dir: &Path) -> Result<Vec<serde_json::Map<String, serde_json::Value>>> {
    let path = dir.join(learner::run_dir::METRICS_FILE);
    let Ok(text) = common::files::read_text(&path) else { return Ok(Vec::new()) };
    parse_metrics(&text, &path)
}

/// The lines of a `metrics.jsonl` file, each one JSON object.
pub fn parse_metrics(text: &str, path: &Path) -> Result<Vec<serde_json::Map<String, Value>>> {
    text.lines()
        .enumerate()
        .map(|(i, l)| match serde_json::from_str(l) {
            Ok(Value::Object(m)) => Ok(m),
            _ => bail!("{}: line {} is not a JSON object", path.display(), i + 1),
        })
        .collect()
}

fn load(dir: &Path) -> Result<Run> {
    let path = dir.join("metrics.jsonl");
    let text = common::files::read_text(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    let rows = parse_metrics(&text, &path)?;
    let config = common::files::read_text(dir.join("config.toml")).unwrap_or_default();
    // A directory without a config (the mean of HERF's tasks trained apart) has no seed to show.
    let seed = config.lines().find_map(|l| l.strip_prefix("seed = ")).map(|s| format!("seed {s}, "));
    let wall = rows.last().and_then(|r| r.get(common::metrics::WALL_S)).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let name = dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Run { label: format!("{name} ({}{:.0} min)", seed.unwrap_or_default(), wall / 60.0), rows })
}

pub fn plot(dirs: &[PathBuf], metrics: &[String], out: &Path, title: &str) -> Result<()> {
    let runs = dirs.iter().map(|d| load(d)).collect::<Result<Vec<_>>>()?;
    // Every metric's points first: a missing metric is refused before the SVG file is created.
    let mut all_series = Vec::new();
    for metric in metrics {
        let series: Vec<Vec<(f64, f64)>> = runs
            .iter()
            .map(|r| {
                r.rows
                    .iter()
                    .filter_map(|m| Some((m.get("env_steps")?.as_f64()?, m.get(metric)?.as_f64()?)))
                    .filter(|(_, y)| y.is_finite())
                    .collect()
            })
            .collect();
        if series.iter().all(Vec::is_empty) {
            let mut known: Vec<&String> = runs.iter().flat_map(|r| r.rows.iter().flat_map(|m| m.keys())).collect();
            known.sort();
            known.dedup();
            let known: Vec<&str> = known.iter().map(|k| k.as_str()).filter(|k| !k.starts_with("actors/")).collect();
            bail!("no values of {metric} in the runs (their metrics: {})", known.join(", "));
        }
        all_series.push(series);
    }
    let height = 40 + 300 * metrics.len() as u32;
    // Drawn into memory, then written as every file is (common::files).
    let mut text = String::new();
    draw(&mut text, (900, height), &runs, metrics, &all_series, title)?;
    common::files::write_atomic(out, text.as_bytes())?;
    Ok(())
}

fn draw(
    text: &mut String,
    size: (u32, u32),
    runs: &[Run],
    metrics: &[String],
    all_series: &[Vec<Vec<(f64, f64)>>],
    title: &str,
) -> Result<()> {
    let root = SVGBackend::with_string(text, size).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let panels = root.split_evenly((metrics.len(), 1));
    for ((panel, metric), series) in panels.iter().zip(metrics).zip(all_series) {
        let points = series.iter().flatten();
        let (x_max, y_min, y_max) = points.fold((1.0f64, f64::INFINITY, f64::NEG_INFINITY), |(x, lo, hi), (px, py)| {
            (x.max(*px), lo.min(*py), hi.max(*py))
        });
        let pad = ((y_max - y_min) * 0.05).max(1e-6);
        let mut chart = ChartBuilder::on(panel)
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .caption(metric, ("sans-serif", 16))
            .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))?;
        chart.configure_mesh().x_desc("env steps").draw()?;
        for (i, (run, pts)) in runs.iter().zip(series).enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
                .label(run.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}

/// `launcher plot`: per-epoch metrics of one or more runs against env steps (SVG).
#[derive(clap::Args)]
pub struct PlotArgs {
    #[arg(required = true)]
    run_dirs: Vec<PathBuf>,
    /// Metric names as in metrics.jsonl; one panel each.
    #[arg(long = "metric", default_value = common::metrics::EVAL_RETURN)]
    metrics: Vec<String>,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value = "")]
    title: String,
}

impl PlotArgs {
    pub fn run(self) -> Result<()> {
        crate::args::distinct("--metric", &self.metrics)?;
        let dirs: Vec<String> = self.run_dirs.iter().map(|d| d.display().to_string()).collect();
        crate::args::distinct("the run directories", &dirs)?;
        plot(&self.run_dirs, &self.metrics, &self.out, &self.title)
    }
}
