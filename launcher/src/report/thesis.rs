//! The thesis's own per-seed tables (half_cheetah: Fig. 12.4 and 12.5; ant: Fig. 12.7), set beside
//! the report's seeds: the thesis's values, mean and range, ours with the epoch each was taken at,
//! how many of ours fall inside the thesis's range, and P(ours > thesis) — the chance a seed here
//! beats a seed there (0.5: no ordering between the two sets).
//!
//! The thesis's seeds are numbered 1-5 and ours from 0 on different random streams: seed k here
//! is not seed k there, so only the sets are compared.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use common::sim::env::EnvKind;
use common::stats::{self, Bootstrap, REPS, percent_increase as percent};

use super::Row;
use crate::pipeline::StageKind;

/// The epoch the thesis's tables were taken at (its budget, every stage).
const THESIS_EPOCHS: u64 = 1000;

/// One column of a thesis table: what it is, where our value comes from, the thesis's 5 seeds.
struct Column {
    name: &'static str,
    figure: &'static str,
    stage: StageKind,
    metric: &'static str,
    thesis: [f64; 5],
}

/// The thesis's per-seed tables for `env` (none for an env the thesis did not tabulate).
fn columns(env: EnvKind) -> Vec<Column> {
    use common::metrics::{EVAL_ORIGINAL_RETURN, EVAL_RETURN};
    let col = |name, figure, stage, metric, thesis| Column { name, figure, stage, metric, thesis };
    match env {
        EnvKind::HalfCheetah => vec![
            col("DIAYN", "12.4", StageKind::Diayn, EVAL_RETURN, [3838.0, 3755.0, 3747.0, 3847.0, 3844.0]),
            col(
                "discriminator-retrained",
                "12.4",
                StageKind::Retrain,
                EVAL_RETURN,
                [2838.0, 1614.0, 2133.0, 2430.0, 1414.0],
            ),
            col(
                "curriculum",
                "12.4",
                StageKind::Curriculum,
                EVAL_ORIGINAL_RETURN,
                [3329.0, 2071.0, 2576.0, 2821.0, 1689.0],
            ),
            col(
                "distilled only (original disc.)",
                "12.5",
                StageKind::Distilled,
                EVAL_ORIGINAL_RETURN,
                [2917.0, 1364.0, 2230.0, 2115.0, 1158.0],
            ),
            col(
                "distilled score (own student)",
                "12.5",
                StageKind::Distilled,
                EVAL_RETURN,
                [3677.0, 3048.0, 3386.0, 3549.0, 2389.0],
            ),
        ],
        EnvKind::Ant => vec![
            col("DIAYN", "12.7", StageKind::Diayn, EVAL_RETURN, [3519.0, -3289.0, 3813.0, -426.0, 3881.0]),
            col(
                "discriminator-retrained",
                "12.7",
                StageKind::Retrain,
                EVAL_RETURN,
                [1071.0, -2648.0, -873.0, -2303.0, 1688.0],
            ),
            col(
                "curriculum",
                "12.7",
                StageKind::Curriculum,
                EVAL_ORIGINAL_RETURN,
                [1458.0, -2721.0, -638.0, -1885.0, 1255.0],
            ),
        ],
        EnvKind::Hopper => Vec::new(),
    }
}

/// The thesis's claims as (label, X column, Y column): its % is X over Y.
const CLAIMS: [(&str, &str, &str); 2] = [
    ("curriculum vs retrained", "curriculum", "discriminator-retrained"),
    ("curriculum vs distilled only", "curriculum", "distilled only (original disc.)"),
];

/// (epoch, value) of the last row of `rows` that has `metric`.
fn last_with_epoch(rows: &[Row], metric: &str) -> Option<(f64, f64)> {
    rows.iter().rev().find_map(|r| Some((r.get("epoch")?.as_f64()?, r.get(metric)?.as_f64()?)))
}

fn mean(v: &[f64]) -> f64 {
    stats::average(v.iter().copied()).unwrap_or(f64::NAN)
}

fn list(values: impl IntoIterator<Item = String>) -> String {
    values.into_iter().collect::<Vec<_>>().join(", ")
}

/// The section (markdown); empty for an env without thesis tables or before any of its stages ran.
/// `runs[i]` holds seed `seeds[i]`'s metrics by stage name.
pub fn section(env: EnvKind, seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>]) -> String {
    let cols = columns(env);
    // Ours per column: (seed, epoch, value).
    let ours: Vec<Vec<(u64, f64, f64)>> = cols
        .iter()
        .map(|c| {
            seeds
                .iter()
                .zip(runs)
                .filter_map(|(&s, r)| {
                    let (e, v) = last_with_epoch(r.get(c.stage.name())?, c.metric)?;
                    Some((s, e, v))
                })
                .collect()
        })
        .collect();
    if ours.iter().all(Vec::is_empty) {
        return String::new();
    }
    let figures = list(
        cols.iter().map(|c| c.figure).collect::<std::collections::BTreeSet<_>>().iter().map(|f| format!("Fig. {f}")),
    );
    let mut out = format!("## Beside the thesis's five seeds ({figures})\n\n");
    let _ = writeln!(
        out,
        "The thesis's per-seed values (its seeds 1-5, at epoch {THESIS_EPOCHS}) beside this pipeline's (seed: \
         value @ the epoch of its last validation). Seeds here are not the thesis's seeds, so the two are \
         compared as sets: how many of ours fall inside the thesis's range, and P(ours > thesis), the \
         chance that a seed here beats a seed there (ties a half; 0.5: neither set ranks above the other), \
         with its 95 % bootstrap interval once 2 seeds of ours exist.\n"
    );
    super::tables::header(
        &mut out,
        &[
            "quantity",
            "thesis per seed",
            "thesis mean",
            "thesis range",
            "ours per seed",
            "ours mean",
            "inside the thesis's range",
            "P(ours > thesis)",
        ],
    );
    let mut boot = Bootstrap::new(0, REPS);
    for (c, ours) in cols.iter().zip(&ours) {
        let (lo, hi) = stats::min_max(c.thesis).expect("the thesis has five seeds");
        let thesis_cells = [
            format!("{} (Fig. {})", c.name, c.figure),
            list(c.thesis.iter().map(|v| format!("{v:.0}"))),
            format!("{:.1}", mean(&c.thesis)),
            format!("{lo:.0}..{hi:.0}"),
        ];
        if ours.is_empty() {
            let cells = [&thesis_cells[..], &["—".into(), "—".into(), "—".into(), "—".into()]].concat();
            super::tables::row(&mut out, &cells);
            continue;
        }
        let values: Vec<f64> = ours.iter().map(|o| o.2).collect();
        let inside = values.iter().filter(|v| (lo..=hi).contains(*v)).count();
        let above = values.iter().filter(|v| **v > hi).count();
        let below = values.len() - inside - above;
        let x: Vec<Vec<f64>> = values.iter().map(|v| vec![*v]).collect();
        let y: Vec<Vec<f64>> = c.thesis.iter().map(|v| vec![*v]).collect();
        let p = if x.len() >= 2 {
            let e = boot.probability_of_improvement(&x, &y);
            format!("{:.2} [{:.2}, {:.2}]", e.point, e.low, e.high)
        } else {
            format!("{:.2} (1 seed)", stats::probability_of_improvement(&x, &y))
        };
        let ours_cells = [
            list(ours.iter().map(|(s, e, v)| format!("{s}: {v:.1} @ {e:.0}"))),
            format!("{:.1}", mean(&values)),
            format!("{inside} of {} ({above} above, {below} below)", values.len()),
            p,
        ];
        super::tables::row(&mut out, &[&thesis_cells[..], &ours_cells].concat());
    }
    out.push('\n');
    let by_name = |name: &str| cols.iter().position(|c| c.name == name);
    let mut claims = String::new();
    for (label, x, y) in CLAIMS {
        let (Some(x), Some(y)) = (by_name(x), by_name(y)) else { continue };
        let (tx, ty) = (&cols[x].thesis, &cols[y].thesis);
        let thesis_per_seed = list(tx.iter().zip(ty).map(|(a, b)| format!("{:+.0}", percent(*a, *b))));
        let ys: BTreeMap<u64, f64> = ours[y].iter().map(|(s, _, v)| (*s, *v)).collect();
        let pairs: Vec<(u64, f64, f64)> =
            ours[x].iter().filter_map(|(s, _, vx)| Some((*s, *vx, *ys.get(s)?))).collect();
        let (ours_per_seed, ours_ratio) = if pairs.is_empty() {
            ("—".to_string(), "—".to_string())
        } else {
            let (xs, yv): (Vec<f64>, Vec<f64>) = pairs.iter().map(|(_, a, b)| (*a, *b)).unzip();
            (
                list(pairs.iter().map(|(s, a, b)| format!("{s}: {:+.1}", percent(*a, *b)))),
                format!("{:+.1}", percent(mean(&xs), mean(&yv))),
            )
        };
        let cells = [
            label.to_string(),
            thesis_per_seed,
            format!("{:+.1}", percent(mean(tx), mean(ty))),
            ours_per_seed,
            ours_ratio,
        ];
        super::tables::row(&mut claims, &cells);
    }
    if !claims.is_empty() {
        out.push_str("The thesis's claims in % (100·(X − Y)/|Y|; of the means: the ratio its tables report).\n\n");
        super::tables::header(
            &mut out,
            &[
                "claim",
                "thesis per seed (%)",
                "thesis, of the means (%)",
                "ours per seed (%)",
                "ours, of the means (%)",
            ],
        );
        out.push_str(&claims);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(json: &[&str]) -> Vec<Row> {
        json.iter().map(|j| serde_json::from_str(j).unwrap()).collect()
    }

    #[test]
    fn the_thesis_tables_give_the_averages_it_prints() {
        // Fig. 12.4: 3806.2, 2085.8, 2497.2, +20 %; Fig. 12.5: 1957, 3210, +28 %; Fig. 12.7: 1499.6, -613,
        // -506.2, +17 %.
        let m = |env, i: usize| (mean(&columns(env)[i].thesis) * 10.0).round() / 10.0;
        let hc = EnvKind::HalfCheetah;
        assert_eq!([m(hc, 0), m(hc, 1), m(hc, 2), m(hc, 3), m(hc, 4)], [3806.2, 2085.8, 2497.2, 1956.8, 3209.8]);
        assert_eq!([m(EnvKind::Ant, 0), m(EnvKind::Ant, 1), m(EnvKind::Ant, 2)], [1499.6, -613.0, -506.2]);
        let ratio = |env, x: usize, y: usize| percent(m(env, x), m(env, y)).round();
        assert_eq!([ratio(hc, 2, 1), ratio(hc, 2, 3), ratio(EnvKind::Ant, 2, 1)], [20.0, 28.0, 17.0]);
        // Its per-seed % as printed (Fig. 12.7: 36, -3, 27, 18, -26).
        let ant = columns(EnvKind::Ant);
        let per_seed: Vec<f64> =
            ant[2].thesis.iter().zip(&ant[1].thesis).map(|(a, b)| percent(*a, *b).round()).collect();
        assert_eq!(per_seed, [36.0, -3.0, 27.0, 18.0, -26.0]);
    }

    #[test]
    fn ours_stand_beside_the_thesis_with_the_epoch_of_each_value() {
        let seed0 = BTreeMap::from([
            (
                "diayn".to_string(),
                rows(&[
                    r#"{"epoch": 10, "eval/return": 1.0}"#,
                    r#"{"epoch": 20, "eval/return": 3600.0}"#,
                    r#"{"epoch": 21}"#,
                ]),
            ),
            ("retrain".to_string(), rows(&[r#"{"epoch": 30, "eval/return": 2000.0}"#])),
            ("curriculum".to_string(), rows(&[r#"{"epoch": 30, "eval/return": 9.0, "eval/original_return": 2500.0}"#])),
        ]);
        let seed1 = BTreeMap::from([("diayn".to_string(), rows(&[r#"{"epoch": 20, "eval/return": 3900.0}"#]))]);
        let s = section(EnvKind::HalfCheetah, &[0, 1], &[seed0, seed1]);
        assert!(s.starts_with("## Beside the thesis's five seeds (Fig. 12.4, Fig. 12.5)\n"), "{s}");
        // 3600 is below the thesis's 3747..3847, 3900 above; each beats 0 and 5 of the 5 thesis seeds.
        let p = stats::probability_of_improvement(
            &[vec![3600.0], vec![3900.0]],
            &[3838.0, 3755.0, 3747.0, 3847.0, 3844.0].map(|v| vec![v]),
        );
        assert_eq!(p, 0.5);
        assert!(
            s.contains("| DIAYN (Fig. 12.4) | 3838, 3755, 3747, 3847, 3844 | 3806.2 | 3747..3847 | 0: 3600.0 @ 20, 1: 3900.0 @ 20 | 3750.0 | 0 of 2 (1 above, 1 below) | 0.50 ["),
            "{s}"
        );
        assert!(s.contains("| curriculum (Fig. 12.4) | 3329, 2071, 2576, 2821, 1689 | 2497.2 | 1689..3329 | 0: 2500.0 @ 30 | 2500.0 | 1 of 1 (0 above, 0 below) | 0.40 (1 seed) |"), "{s}");
        assert!(s.contains("| distilled only (original disc.) (Fig. 12.5) | 2917, 1364, 2230, 2115, 1158 | 1956.8 | 1158..2917 | — | — | — | — |"), "{s}");
        assert!(s.contains("| curriculum vs retrained | +17, +28, +21, +16, +19 | +19.7 | 0: +25.0 | +25.0 |"), "{s}");
        assert!(s.contains("| curriculum vs distilled only | +14, +52, +16, +33, +46 | +27.6 | — | — |"), "{s}");
        assert_eq!(section(EnvKind::Hopper, &[0, 1], &[BTreeMap::new(), BTreeMap::new()]), "");
        assert_eq!(section(EnvKind::Ant, &[0], &[BTreeMap::new()]), "", "no stage ran yet");
    }
}
