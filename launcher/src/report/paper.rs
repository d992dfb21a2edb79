//! The CLAD paper's own curves beside ours (`CLAD-camera-ready.pdf` in CLAD-pytorch 456a56aa):
//! its 5-seed means at epochs 250, 500, 750 and 1000 and its band at 1000, read from the PDF's
//! vector paths by `scripts/peers/paper_figures.py` (every 5th epoch of every curve in
//! docs/evidence/paper_figures/). The paper's curves are smoothed — consecutive epochs differ by a
//! few return units where one seed's validations differ by hundreds; how is not said — so ours at
//! epoch E is the mean of a seed's validations in (E − 50, E + 50], the last 50 epochs at 1000.
//! The paper's seeds are not ours: the sets are compared, and the order of the agents.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use common::metrics::{EVAL_ORIGINAL_RETURN, EVAL_RETURN};
use common::sim::env::EnvKind;
use common::stats;

use super::Row;

/// The epochs the paper's values are read at.
const EPOCHS: [f64; 4] = [250.0, 500.0, 750.0, 1000.0];
/// Ours at epoch E: the validations in (E − WINDOW, E + WINDOW].
const WINDOW: f64 = 50.0;

/// One curve of a paper figure: our stage that corresponds to it, the paper's mean at `EPOCHS`,
/// and the half-width of its (symmetric) band at epoch 1000.
struct Curve {
    figure: &'static str,
    label: &'static str,
    stage: &'static str,
    paper: [f64; 4],
    band: f64,
    /// Which discriminator our value is on, where a figure's curves are scored on one.
    scored_on: Option<&'static str>,
}

/// A figure: its title (what its curves are) and curves, for `env`.
struct Figure {
    title: &'static str,
    curves: Vec<Curve>,
}

/// What the curriculum's Fig. 9 value is scored on, as the paper's curve is: the discriminator it
/// trains on, which is a student until its switch.
const CURRICULUM_SCORED_ON: &str = "the one it trains on (its student to the switch, then the original)";

fn figures(env: EnvKind) -> Vec<Figure> {
    let c = |figure, label, stage, paper, band| Curve { figure, label, stage, paper, band, scored_on: None };
    let on = |scored_on, curve: Curve| Curve { scored_on: Some(scored_on), ..curve };
    let finetune = |curves| Figure {
        title: "fine-tuning on the running task (Fig. 3; the paper's band: mean ± its half-width, unnamed)",
        curves,
    };
    // Fig. 9: the discriminator-based return of each agent's training (the curriculum's first
    // half on its distilled discriminator), "average of a sampled subset of 50 skills"; ours:
    // the validation on the discriminator each stage trains on.
    let fig9 = |curves| Figure {
        title: "the discriminator's return, retraining vs curriculum (Fig. 9; the paper: training episodes)",
        curves,
    };
    match env {
        EnvKind::HalfCheetah => vec![
            finetune(vec![
                c("3", "CLAD", "finetune_curriculum", [6089.0, 6942.0, 7406.0, 7731.0], 659.0),
                c("3", "Retrained", "finetune_retrain", [5370.0, 6522.0, 7155.0, 7490.0], 479.0),
                c("3", "DIAYN", "finetune_diayn", [3183.0, 4988.0, 5834.0, 6359.0], 465.0),
                c("3", "Random", "finetune_random", [2592.0, 4772.0, 5728.0, 6304.0], 123.0),
            ]),
            Figure {
                title: "multi-task HERF, the mean over its 25 tasks (Fig. 1 right, Fig. 10)",
                curves: vec![
                    c("1", "CLAD", "herf_curriculum", [1002.0, 1140.0, 1251.0, 1312.0], 101.0),
                    c("10", "Distilled only", "herf_distilled", [779.0, 1031.0, 1115.0, 1204.0], 137.0),
                    c("1", "Retrained", "herf_retrain", [613.0, 827.0, 970.0, 1062.0], 140.0),
                    c("1", "DIAYN", "herf_diayn", [398.0, 682.0, 800.0, 857.0], 171.0),
                    c("1", "Random", "herf_random", [134.0, 418.0, 630.0, 745.0], 67.0),
                ],
            },
            fig9(vec![
                on(CURRICULUM_SCORED_ON, c("9", "Curriculum", "curriculum", [2412.0, 2296.0, 2382.0, 2816.0], 505.0)),
                on("the original", c("9", "Retraining", "retrain", [1249.0, 1575.0, 1983.0, 2312.0], 529.0)),
            ]),
        ],
        EnvKind::Ant => vec![
            finetune(vec![
                c("3", "CLAD", "finetune_curriculum", [1321.0, 1630.0, 1981.0, 2086.0], 222.0),
                c("3", "Retrained", "finetune_retrain", [1226.0, 1568.0, 1823.0, 2022.0], 198.0),
                c("3", "DIAYN", "finetune_diayn", [778.0, 873.0, 908.0, 948.0], 978.0),
                c("3", "Random", "finetune_random", [334.0, 638.0, 728.0, 886.0], 62.0),
            ]),
            fig9(vec![
                c("9", "Curriculum", "curriculum", [-29.0, 972.0, 802.0, 1041.0], 2857.0),
                c("9", "Retraining", "retrain", [-2460.0, -1778.0, -671.0, -350.0], 2166.0),
            ]),
        ],
        EnvKind::Hopper => vec![
            finetune(vec![
                c("3", "CLAD", "finetune_curriculum", [2837.0, 3100.0, 3167.0, 3215.0], 45.0),
                c("3", "Retrained", "finetune_retrain", [2580.0, 2905.0, 3029.0, 3173.0], 126.0),
                c("3", "DIAYN", "finetune_diayn", [2399.0, 2906.0, 3038.0, 3060.0], 52.0),
                c("3", "Random", "finetune_random", [2004.0, 2681.0, 3008.0, 3077.0], 89.0),
            ]),
            fig9(vec![
                c("9", "Curriculum", "curriculum", [31.0, 563.0, 1115.0, 1802.0], 672.0),
                c("9", "Retraining", "retrain", [-975.0, 900.0, 1645.0, 1922.0], 256.0),
            ]),
        ],
    }
}

/// A seed's mean validation return in (epoch − WINDOW, epoch + WINDOW] (at 1000: the last 50).
fn near(rows: &[Row], epoch: f64, metric: &str) -> Option<f64> {
    let curve = super::curve(rows, metric);
    stats::average(curve.into_iter().filter(|&(e, _)| epoch - WINDOW < e && e <= epoch + WINDOW).map(|(_, v)| v))
}

fn cells(values: &[Option<f64>]) -> String {
    let show = |v: &Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.0}"));
    values.iter().map(show).collect::<Vec<_>>().join(" / ")
}

/// The labels of `values` (label, value at 1000), highest first.
fn order(values: &[(&str, f64)]) -> String {
    let mut v = values.to_vec();
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v.iter().map(|(l, _)| *l).collect::<Vec<_>>().join(" > ")
}

/// Where a figure's curriculum row is scored on its student, the curriculum on the original
/// discriminator at the same epochs: like with like beside the retrained agent's row.
fn on_the_original(figure: &Figure, seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>]) -> Option<String> {
    let curve = figure.curves.iter().find(|c| c.scored_on == Some(CURRICULUM_SCORED_ON))?;
    let per_seed: Vec<Vec<Option<f64>>> = runs
        .iter()
        .zip(seeds)
        .filter_map(|(r, _)| r.get(curve.stage).filter(|rows| !rows.is_empty()))
        .map(|rows| EPOCHS.iter().map(|&e| near(rows, e, EVAL_ORIGINAL_RETURN)).collect())
        .collect();
    if per_seed.is_empty() {
        return None;
    }
    let mean: Vec<Option<f64>> =
        (0..EPOCHS.len()).map(|i| stats::average(per_seed.iter().filter_map(|v| v[i]))).collect();
    Some(format!(
        "Scored on the original discriminator, as the retrained agent is, the curriculum's `{}` is {} at 250 / 500 / 750 / 1000 (mean over seeds).",
        EVAL_ORIGINAL_RETURN,
        cells(&mean)
    ))
}

/// The section (markdown); empty for an env whose stages of the paper's figures have not run.
/// `runs[i]` holds seed `seeds[i]`'s metrics by stage name.
pub fn section(env: EnvKind, seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>]) -> String {
    let mut body = String::new();
    // The figures that have a row, for the heading (ant and hopper: no HERF, so no Fig. 1, 10).
    let mut shown: Vec<&str> = Vec::new();
    for figure in figures(env) {
        let mut rows = String::new();
        let (mut paper_end, mut ours_end) = (Vec::new(), Vec::new());
        for curve in &figure.curves {
            // Per seed that ran the stage: its value near each epoch.
            let per_seed: Vec<(u64, Vec<Option<f64>>)> = seeds
                .iter()
                .zip(runs)
                .filter_map(|(&s, r)| {
                    let rows = r.get(curve.stage).filter(|rows| !rows.is_empty())?;
                    Some((s, EPOCHS.iter().map(|&e| near(rows, e, EVAL_RETURN)).collect()))
                })
                .collect();
            if per_seed.is_empty() {
                continue;
            }
            let over_seeds: Vec<Option<f64>> =
                (0..EPOCHS.len()).map(|i| stats::average(per_seed.iter().filter_map(|(_, v)| v[i]))).collect();
            let end = over_seeds[EPOCHS.len() - 1];
            let paper_at_end = curve.paper[EPOCHS.len() - 1];
            paper_end.push((curve.label, paper_at_end));
            if let Some(end) = end {
                ours_end.push((curve.label, end));
            }
            let at_end = per_seed.iter().filter_map(|(s, v)| Some(format!("{s}: {:.0}", v[EPOCHS.len() - 1]?)));
            let gap = end.map_or("—".to_string(), |e| {
                format!("{:+.0} ({:+.1} bands)", e - paper_at_end, (e - paper_at_end) / curve.band)
            });
            if !shown.contains(&curve.figure) {
                shown.push(curve.figure);
            }
            let stage = match curve.scored_on {
                Some(d) => format!("`{}` on {d}", curve.stage),
                None => format!("`{}`", curve.stage),
            };
            let _ = writeln!(
                rows,
                "| {} (Fig. {}) | {stage} | {} | ±{:.0} | {} | {} | {gap} |",
                curve.label,
                curve.figure,
                cells(&curve.paper.map(Some)),
                curve.band,
                cells(&over_seeds),
                at_end.collect::<Vec<_>>().join(", "),
            );
        }
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(body, "### {}\n", figure.title);
        super::tables::header(
            &mut body,
            &[
                "paper's curve",
                "our stage",
                "paper at 250 / 500 / 750 / 1000",
                "paper's band at 1000",
                "ours at 250 / 500 / 750 / 1000 (mean over seeds)",
                "ours at 1000 per seed",
                "ours − paper at 1000",
            ],
        );
        body.push_str(&rows);
        // The order of the agents that ran, once each has a value at 1000.
        if ours_end.len() == paper_end.len() && paper_end.len() > 1 {
            let _ = writeln!(body, "\nAt 1000, the paper: {}; ours: {}.", order(&paper_end), order(&ours_end));
        }
        if let Some(line) = on_the_original(&figure, seeds, runs) {
            let _ = writeln!(body, "\n{line}");
        }
        body.push('\n');
    }
    if body.is_empty() {
        return String::new();
    }
    shown.sort_by_key(|f| f.parse::<u32>().unwrap_or(u32::MAX));
    let mut out = format!("## Beside the CLAD paper's curves (its Fig. {})\n\n", shown.join(", "));
    out.push_str(
        "The paper's 5-seed means, read from the vector curves of its PDF (`scripts/peers/paper_figures.py`; \
         every curve in docs/evidence/paper_figures/). Its curves are smoothed (how is not said), so ours at \
         epoch E is each seed's mean validation return in (E − 50, E + 50], the last 50 epochs at 1000; \
         the gap is also given in the paper's band half-widths. Its seeds are not ours: sets and orders \
         are compared.\n\n",
    );
    out.push_str(&body);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(returns: impl Fn(u64) -> f64) -> Vec<Row> {
        (1..=1000u64)
            .map(|e| serde_json::from_value(serde_json::json!({"epoch": e, EVAL_RETURN: returns(e)})).unwrap())
            .collect()
    }

    #[test]
    fn ours_is_the_mean_of_the_validations_around_each_epoch() {
        let r = rows(|e| e as f64);
        // (200, 300] → 250.5; (950, 1000] → 975.5.
        assert_eq!(near(&r, 250.0, EVAL_RETURN), Some(250.5));
        assert_eq!(near(&r, 1000.0, EVAL_RETURN), Some(975.5));
        assert_eq!(near(&r[..100], 500.0, EVAL_RETURN), None);
    }

    #[test]
    fn the_section_sets_ours_beside_the_paper_with_the_order_of_the_agents_that_ran() {
        let seed = |offset: f64| {
            let mut m = BTreeMap::new();
            for (stage, level) in
                [("finetune_curriculum", 2000.0), ("finetune_retrain", 1500.0), ("finetune_diayn", 1000.0)]
            {
                m.insert(stage.to_string(), rows(|_| level + offset));
            }
            m
        };
        let mut runs = [seed(0.0), seed(100.0)];
        runs[1].insert("finetune_random".into(), Vec::new()); // its directory, nothing validated yet
        let md = section(EnvKind::Ant, &[0, 1], &runs);
        assert!(md.starts_with("## Beside the CLAD paper's curves (its Fig. 3)\n\n"), "{md}");
        let row = "| CLAD (Fig. 3) | `finetune_curriculum` | 1321 / 1630 / 1981 / 2086 | ±222 | \
                   2050 / 2050 / 2050 / 2050 | 0: 2000, 1: 2100 | -36 (-0.2 bands) |";
        assert!(md.contains(row), "{md}");
        // Random has not run: no row; the order is of the agents that ran, in both.
        assert!(!md.contains("`finetune_random`"), "{md}");
        assert!(
            md.contains("\nAt 1000, the paper: CLAD > Retrained > DIAYN; ours: CLAD > Retrained > DIAYN.\n"),
            "{md}"
        );
        assert!(!md.contains("`retrain`") && !md.contains("### the discriminator"), "no retrain stage: {md}");

        runs[0].insert("finetune_random".into(), rows(|_| 1200.0));
        let md = section(EnvKind::Ant, &[0, 1], &runs);
        assert!(
            md.contains(
                "At 1000, the paper: CLAD > Retrained > DIAYN > Random; ours: CLAD > Retrained > Random > DIAYN."
            ),
            "{md}"
        );
        assert_eq!(section(EnvKind::Ant, &[0], &[BTreeMap::new()]), "");
    }

    #[test]
    fn the_paper_values_are_those_its_csv_files_hold() {
        // docs/evidence/paper_figures/*.csv: each constant is that curve's mean at its epoch.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/evidence/paper_figures");
        let file = |figure: &str| match figure {
            "1" => "fig1_herf.csv",
            "3" => "fig3_finetune.csv",
            "9" => "fig9_retraining_vs_curriculum.csv",
            "10" => "fig10_herf_distilled_only.csv",
            f => panic!("figure {f}"),
        };
        for (env, panel) in [(EnvKind::HalfCheetah, "Cheetah"), (EnvKind::Ant, "Ant"), (EnvKind::Hopper, "Hopper")] {
            for curve in figures(env).iter().flat_map(|f| &f.curves) {
                let text = std::fs::read_to_string(dir.join(file(curve.figure))).unwrap();
                let panel = if ["1", "10"].contains(&curve.figure) { "Multi-task HERF" } else { panel };
                let at = |epoch: f64| -> (f64, f64) {
                    let line = text
                        .lines()
                        .find(|l| l.starts_with(&format!("{panel},{},{epoch},", curve.label)))
                        .unwrap_or_else(|| panic!("{panel} {} {epoch}", curve.label));
                    let f: Vec<f64> = line.split(',').skip(3).map(|v| v.parse().unwrap()).collect();
                    (f[0], (f[2] - f[1]) / 2.0)
                };
                for (i, &e) in EPOCHS.iter().enumerate() {
                    assert_eq!(curve.paper[i], at(e).0.round(), "{panel} {} {e}", curve.label);
                }
                assert_eq!(curve.band, at(1000.0).1.round(), "{panel} {} band", curve.label);
            }
        }
    }
}
