//! The report's SVG plots: validation curves over epochs per stage, mean and range over seeds.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::{Row, curve, herf_classes};
use crate::pipeline::{Pipeline, StageKind, seed_dir};

/// One labelled quantity over seeds: a curve per seed.
pub struct Series {
    pub label: String,
    pub per_seed: Vec<Vec<(f64, f64)>>,
}

/// (x, line, band's low, band's high) at each x: the mean and min..max over seeds, or a point
/// estimate and its interval.
pub type Envelope = Vec<(f64, f64, f64, f64)>;

/// From this many seeds on, a curve's band is the 95 % bootstrap interval of the mean over seeds;
/// below it, the min..max.
pub const MIN_SEEDS_FOR_INTERVAL: usize = 3;

/// Replications per point of a curve's interval (a curve has up to ~1000 points).
const CURVE_REPS: usize = 2000;

/// Mean over seeds at each x every seed has (x rounded to an integer: epochs, percent), with the
/// 95 % percentile-bootstrap interval of that mean from `MIN_SEEDS_FOR_INTERVAL` seeds on, the min
/// and max below (`band_note` says which).
fn envelope(per_seed: &[Vec<(f64, f64)>]) -> Envelope {
    let mut at: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
    for c in per_seed.iter().filter(|c| !c.is_empty()) {
        for &(x, y) in c {
            at.entry(x.round() as i64).or_default().push(y);
        }
    }
    let n = seeds_with_data(per_seed);
    let mut boot = common::stats::Bootstrap::new(0, CURVE_REPS);
    at.into_iter()
        .filter(|(_, ys)| ys.len() == n)
        .map(|(x, ys)| {
            if n >= MIN_SEEDS_FOR_INTERVAL {
                let runs: Vec<Vec<f64>> = ys.iter().map(|y| vec![*y]).collect();
                let e = boot.estimate(&runs, common::stats::mean);
                return (x as f64, e.point, e.low, e.high);
            }
            let values = || ys.iter().copied();
            let (lo, hi) = common::stats::min_max(values()).expect("a point has a value per seed");
            (x as f64, common::stats::average(values()).expect("the same"), lo, hi)
        })
        .collect()
}

/// How many of a curve's seeds have points.
fn seeds_with_data(per_seed: &[Vec<(f64, f64)>]) -> usize {
    per_seed.iter().filter(|c| !c.is_empty()).count()
}

/// How many seeds each curve has (curves without any left out).
fn seed_counts<'a>(series: impl IntoIterator<Item = &'a Series>) -> Vec<usize> {
    series.into_iter().map(|s| seeds_with_data(&s.per_seed)).filter(|n| *n > 0).collect()
}

/// What the bands of these curves are: each curve's band follows its own number of seeds
/// (`envelope`), so a plot whose curves have different numbers says so.
pub fn band_note<'a>(series: impl IntoIterator<Item = &'a Series>) -> &'static str {
    let counts = seed_counts(series);
    let enough = |n: &usize| *n >= MIN_SEEDS_FOR_INTERVAL;
    if counts.iter().all(|n| *n <= 1) {
        "line = the one seed (no band)"
    } else if counts.iter().all(enough) {
        "line = mean, band = its 95 % bootstrap interval over seeds"
    } else if !counts.iter().any(enough) {
        "line = mean, band = min..max over seeds (an interval needs 3 or more)"
    } else {
        "line = mean, band = its 95 % bootstrap interval over seeds for a curve of 3 or more seeds, min..max for fewer"
    }
}

/// A seeded plot's note: the seeds that have a curve in it (of `seeds`, the report's, in the
/// order of `Series::per_seed`) and what its bands are.
fn seeds_note(seeds: &[u64], panels: &[(String, Vec<Series>)]) -> String {
    let series = || panels.iter().flat_map(|(_, s)| s);
    let shown: Vec<u64> = (seeds.iter().enumerate())
        .filter(|(i, _)| series().any(|s| s.per_seed.get(*i).is_some_and(|c| !c.is_empty())))
        .map(|(_, seed)| *seed)
        .collect();
    format!("seeds {shown:?}; {}", band_note(series()))
}

/// A panel of lines with shaded bands; returns false if there was nothing to draw.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_desc: &str,
    env: &[(String, Envelope)],
) -> Result<bool>
where
    DB::ErrorType: 'static,
{
    let env: Vec<&(String, Envelope)> = env.iter().filter(|(_, e)| !e.is_empty()).collect();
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
    let bands: Vec<(String, Vec<(String, Envelope)>)> = panels
        .iter()
        .map(|(t, series)| (t.clone(), series.iter().map(|s| (s.label.clone(), envelope(&s.per_seed))).collect()))
        .collect();
    svg_bands(path, title, x_desc, &bands)
}

/// Like `svg`, with each line and band given as it is (e.g. an estimate and its interval).
pub fn svg_bands(path: &Path, title: &str, x_desc: &str, panels: &[(String, Vec<(String, Envelope)>)]) -> Result<bool> {
    // Drawn into memory, then written as every file is (common::files).
    let mut text = String::new();
    let mut any = false;
    {
        let root = SVGBackend::with_string(&mut text, (900, 40 + 320 * panels.len().max(1) as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        for (area, (t, series)) in root.split_evenly((panels.len().max(1), 1)).iter().zip(panels) {
            any |= draw_panel(area, t, x_desc, series)?;
        }
        root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    common::files::write_atomic(path, text.as_bytes())?;
    Ok(any)
}

/// Every plot of the report that has data: (file name, caption).
pub(super) fn plots(
    root: &Path,
    seeds: &[u64],
    runs: &[BTreeMap<String, Vec<Row>>],
    pipeline: &Pipeline,
) -> Result<Vec<(String, String)>> {
    let curves = |stage: &str, key: &str| -> Vec<Vec<(f64, f64)>> {
        runs.iter().map(|r| r.get(stage).map(|rows| curve(rows, key)).unwrap_or_default()).collect()
    };
    let series = |label: &str, stage: &str, key: &str| Series { label: label.into(), per_seed: curves(stage, key) };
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
    let panels: Vec<(String, Vec<Series>)> = vec![
        (
            "sum of max(log q(z|s'), -8) - log p(z), mean over skills".into(),
            vec![
                series("DIAYN", StageKind::Diayn.name(), common::metrics::EVAL_RETURN),
                series("retrained", StageKind::Retrain.name(), common::metrics::EVAL_RETURN),
                series("curriculum", StageKind::Curriculum.name(), common::metrics::EVAL_ORIGINAL_RETURN),
                series("distilled only", StageKind::Distilled.name(), common::metrics::EVAL_ORIGINAL_RETURN),
            ],
        ),
        (
            "on the discriminator that shapes the reward (curriculum: the current stage)".into(),
            vec![
                series("curriculum", StageKind::Curriculum.name(), common::metrics::EVAL_RETURN),
                series("distilled only", StageKind::Distilled.name(), common::metrics::EVAL_RETURN),
            ],
        ),
    ];
    let caption =
        format!("Validation return on the original discriminator (Fig. 12.3/12.6), {}", seeds_note(seeds, &panels));
    emit("validation.svg", caption, "validation return on the original discriminator", "epoch", panels)?;
    let widths = &pipeline.distilled_widths();
    // A curve per student width of one validation metric.
    let students = |metric: &str| -> Vec<Series> {
        let stage = StageKind::Distill.name();
        widths.iter().map(|w| series(&format!("w{w}"), stage, &common::metrics::eval_student(w, metric))).collect()
    };
    let panels: Vec<(String, Vec<Series>)> = vec![
        ("validation accuracy".into(), students("accuracy")),
        ("validation agreement with the teacher".into(), students("agreement")),
    ];
    let caption =
        format!("Distillation: student accuracy and agreement with the teacher, {}", seeds_note(seeds, &panels));
    emit("distill.svg", caption, "distillation", "epoch", panels)?;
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
            ("DIAYN".into(), per_skill(StageKind::Diayn.name(), common::metrics::EVAL_DISC_RETURN_PER_SKILL)),
            ("retrained".into(), per_skill(StageKind::Retrain.name(), common::metrics::EVAL_DISC_RETURN_PER_SKILL)),
            (
                "curriculum".into(),
                per_skill(StageKind::Curriculum.name(), common::metrics::EVAL_ORIGINAL_RETURN_PER_SKILL),
            ),
        ],
    )?;
    let profile_path = seed_dir(root, seeds[0]).join("profile").join(learner::profile::CSV_FILE);
    if let Ok(text) = common::files::read_text(&profile_path) {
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
    let panels: Vec<(String, Vec<Series>)> = vec![(
        format!("validation return on {}", s.finetune_task),
        s.finetune_agents
            .iter()
            .map(|a| series(a, &StageKind::Finetune.of_agent(a), common::metrics::EVAL_RETURN))
            .collect(),
    )];
    let caption =
        format!("Fine-tuning on task {} by pre-trained agent, {}", s.finetune_task, seeds_note(seeds, &panels));
    emit("finetune.svg", caption, "fine-tuning", "epoch", panels)?;
    let classes = common::sim::tasks::HERF_CLASSES;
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
    let panels: Vec<(String, Vec<Series>)> = classes
        .iter()
        .map(|c| {
            let series = s
                .herf_agents
                .iter()
                .map(|a| Series { label: a.clone(), per_seed: herf_class_curve(&StageKind::Herf.of_agent(a), c) });
            (c.to_string(), series.collect())
        })
        .collect();
    let caption = format!("HERF benchmark per task class (Fig. 12.8-12.14), {}", seeds_note(seeds, &panels));
    emit("herf.svg", caption, "HERF: mean validation return of the class's tasks", "epoch", panels)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelopes_keep_the_epochs_every_seed_has() {
        let e = envelope(&[vec![(1.0, 2.0), (2.0, 4.0)], vec![(1.0, 6.0)], vec![]]);
        assert_eq!(e, [(1.0, 4.0, 2.0, 6.0)]);
    }

    #[test]
    fn a_plots_note_names_the_seeds_it_shows_and_what_its_bands_are() {
        let curve = |per_seed: Vec<Vec<(f64, f64)>>| Series { label: String::new(), per_seed };
        let at = |y: f64| vec![(1.0, y)];
        let panel = |series: Vec<Series>| vec![("panel".to_string(), series)];
        // The report's seeds are 0, 1, 2; these curves (HERF's, say) exist for seeds 0 and 1 only.
        let two = panel(vec![curve(vec![at(1.0), at(2.0), vec![]]), curve(vec![at(3.0), at(4.0), vec![]])]);
        assert_eq!(
            seeds_note(&[0, 1, 2], &two),
            "seeds [0, 1]; line = mean, band = min..max over seeds (an interval needs 3 or more)"
        );
        let three = panel(vec![curve(vec![at(1.0), at(2.0), at(3.0)])]);
        assert_eq!(
            seeds_note(&[0, 1, 2], &three),
            "seeds [0, 1, 2]; line = mean, band = its 95 % bootstrap interval over seeds"
        );
        let mixed = panel(vec![curve(vec![at(1.0), at(2.0), at(3.0)]), curve(vec![at(1.0), vec![], vec![]])]);
        assert_eq!(
            seeds_note(&[4, 5, 6], &mixed),
            "seeds [4, 5, 6]; line = mean, band = its 95 % bootstrap interval over seeds for a curve of 3 or more \
             seeds, min..max for fewer"
        );
        let one = panel(vec![curve(vec![vec![], vec![], at(3.0)]), curve(vec![vec![], vec![], vec![]])]);
        assert_eq!(seeds_note(&[0, 1, 2], &one), "seeds [2]; line = the one seed (no band)");
    }

    #[test]
    fn three_seeds_get_the_interval_of_their_mean() {
        let three = envelope(&[vec![(1.0, 2.0)], vec![(1.0, 6.0)], vec![(1.0, 10.0)]]);
        // Of 3 seeds, one drawn 3 times has probability 1/27 > 2.5 %: the interval is min..max.
        assert_eq!(three, [(1.0, 6.0, 2.0, 10.0)]);
        let curves: Vec<Vec<(f64, f64)>> = [2.0, 4.0, 6.0, 8.0, 10.0].iter().map(|y| vec![(1.0, *y)]).collect();
        let (x, mean, low, high) = envelope(&curves)[0];
        assert_eq!((x, mean), (1.0, 6.0));
        assert!(2.0 < low && low < 6.0 && 6.0 < high && high < 10.0, "{low} {high}");
        assert_eq!(envelope(&curves), envelope(&curves), "seeded");
    }
}
