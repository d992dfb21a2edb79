//! The report's tables: the thesis's Figures 12.4-12.8 from each seed's final validations.

use std::fmt::Write as _;

use common::stats::average;

use super::SeedResults;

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

fn cell(v: Option<f64>) -> String {
    super::over_seeds::number(v, 1)
}

fn frac(v: Option<f64>) -> String {
    super::over_seeds::number(v, 3)
}

/// A markdown table's heading row and the rule under it.
pub(crate) fn header(out: &mut String, names: &[&str]) {
    let _ = writeln!(out, "| {} |\n|{}", names.join(" | "), "---|".repeat(names.len()));
}

/// A markdown table's row.
pub(crate) fn row(out: &mut String, cells: &[String]) {
    let _ = writeln!(out, "| {} |", cells.join(" | "));
}

/// What the selection and before-training columns of the fine-tuning and HERF tables are.
const SELECTED_SKILLS: &str = "At selection: the best skill's score on the task, a maximum over skills \
     (high where returns are noisy); before training: that skill validated again on fresh episodes, before any update.\n\n";

/// The report's tables (markdown) from the seeds' final numbers; `max_return` is the largest
/// possible validation return on a discriminator (episode length × ln(number of skills)).
/// `starts` says how the fine-tuning and the HERF agents started ("fresh Q/V, α = 1").
pub fn tables(seeds: &[SeedResults], max_return: f64, chance: f64, starts: &[String; 2]) -> String {
    let mut out = String::new();
    let avg = |f: &dyn Fn(&SeedResults) -> Option<f64>| average(seeds.iter().filter_map(f));
    out.push_str("## DIAYN's discriminator on its validation rollouts\n\n");
    let _ = writeln!(out, "How often q(z|s') ranks the executed skill first (chance: {:.3}).\n", chance);
    header(&mut out, &["seed", "accuracy"]);
    for s in seeds {
        row(&mut out, &[s.seed.to_string(), frac(s.diayn_accuracy)]);
    }
    out.push('\n');
    out.push_str("## Retraining on the original discriminator (thesis Fig. 12.4 / 12.7)\n\n");
    let _ = writeln!(out, "Largest possible return: {max_return:.1}.\n");
    let versus = ["increase (curriculum vs retrained)", "gain (% of largest)"];
    header(&mut out, &[&["seed", "DIAYN", "discriminator-retrained", "curriculum"][..], &versus].concat());
    let rows = seeds.iter().map(|s| (s.seed.to_string(), s.diayn, s.retrained, s.curriculum));
    for (label, diayn, retrained, curriculum) in rows {
        let (inc, share) = (increase(retrained, curriculum, max_return), gain(retrained, curriculum, max_return));
        row(&mut out, &[label, cell(diayn), cell(retrained), cell(curriculum), inc, share]);
    }
    // The mean row's increase compares the means over the seeds that ran both, as the thesis's
    // table does (its 5 seeds ran every stage); the columns are each over every seed that has it.
    let both = |f: &dyn Fn(&SeedResults) -> Option<f64>| {
        average(seeds.iter().filter(|s| s.retrained.is_some() && s.curriculum.is_some()).filter_map(f))
    };
    let (r, c) = (both(&|s| s.retrained), both(&|s| s.curriculum));
    let (inc, share) = (increase(r, c, max_return), gain(r, c, max_return));
    let means = [avg(&|s| s.diayn), avg(&|s| s.retrained), avg(&|s| s.curriculum)].map(cell);
    row(&mut out, &[&["mean".to_string()][..], &means, &[inc, share]].concat());
    out.push('\n');
    out.push_str("## Distilled-only vs curriculum (thesis Fig. 12.5)\n\n");
    header(
        &mut out,
        &[
            "seed",
            "distilled only (original disc.)",
            "curriculum (original disc.)",
            "increase",
            "gain (% of largest)",
            "distilled score (own student)",
        ],
    );
    for s in seeds {
        let (from, to) = (s.distilled_original, s.curriculum);
        let (inc, share) = (increase(from, to, max_return), gain(from, to, max_return));
        row(&mut out, &[s.seed.to_string(), cell(from), cell(to), inc, share, cell(s.distilled_score)]);
    }
    out.push('\n');
    out.push_str("## Distillation: students on the DIAYN policy's validation rollouts\n\n");
    header(&mut out, &["seed", "width", "accuracy (executed skill)", "agreement with teacher"]);
    for s in seeds {
        for (w, acc, agree) in &s.students {
            row(&mut out, &[s.seed.to_string(), w.to_string(), frac(*acc), frac(*agree)]);
        }
    }
    out.push('\n');
    if seeds.iter().any(|s| !s.finetune.is_empty()) {
        let _ = writeln!(out, "## Fine-tuning on the task (best skill; {})\n", starts[0]);
        out.push_str(SELECTED_SKILLS);
        let columns =
            ["at selection", "before training", "first validation", "best later validation", "final validation"];
        header(&mut out, &[&["seed", "pre-trained agent"][..], &columns].concat());
        for s in seeds {
            for f in &s.finetune {
                let cells = [f.selection, f.fresh, f.first, f.best_later, f.last].map(cell);
                row(&mut out, &[&[s.seed.to_string(), f.agent.clone()][..], &cells].concat());
            }
        }
        out.push('\n');
    }
    if seeds.iter().any(|s| !s.herf.is_empty()) {
        let _ = writeln!(out, "## HERF: mean return over the 25 tasks ({})\n", starts[1]);
        out.push_str(SELECTED_SKILLS);
        header(&mut out, &["seed", "agent", "at selection", "before training", "lowest in epochs 1-20", "final"]);
        for s in seeds {
            for h in &s.herf {
                let cells = [h.selection, h.fresh, h.lowest_first_20, h.last].map(cell);
                row(&mut out, &[&[s.seed.to_string(), h.agent.clone()][..], &cells].concat());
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
        header(&mut out, &[&["seed", "agent"][..], &classes.iter().map(String::as_str).collect::<Vec<_>>()].concat());
        for s in seeds {
            for h in &s.herf {
                let vals = classes.iter().map(|c| cell(h.classes.get(c).copied()));
                row(&mut out, &[s.seed.to_string(), h.agent.clone()].into_iter().chain(vals).collect::<Vec<_>>());
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::report::{Benchmarked, Finetuned};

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
                    fresh: Some(-4.0),
                    first: Some(-10.0),
                    best_later: Some(150.0),
                    last: Some(120.0),
                }],
                herf: vec![Benchmarked {
                    agent: "diayn".into(),
                    selection: Some(40.0),
                    fresh: Some(31.0),
                    lowest_first_20: Some(20.5),
                    last: Some(7.3),
                    classes: BTreeMap::from([("hop".into(), 7.3)]),
                    tasks: BTreeMap::new(),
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
        assert!(t.contains("| 0 | retrain | -3.0 | -4.0 | -10.0 | 150.0 | 120.0 |\n"), "{t}");
        assert!(t.contains("## HERF: mean return over the 25 tasks (Q/V loaded with the policy, α learned)\n"), "{t}");
        assert!(t.contains("| 0 | diayn | 40.0 | 31.0 | 20.5 | 7.3 |\n"), "{t}");
        assert!(t.contains("| seed | agent | hop |\n|---|---|---|\n| 0 | diayn | 7.3 |\n"), "{t}");
    }

    #[test]
    fn the_mean_rows_increase_compares_the_seeds_that_ran_both() {
        let s = |seed, retrained, curriculum| SeedResults { seed, retrained, curriculum, ..Default::default() };
        // Seed 2's curriculum is still running: its retrained agent is in the column's mean
        // ((2000 − 500 + 1250) / 3), not in the increase (seeds 0 and 1: 750 → 1500).
        let seeds = [s(0, Some(2000.0), Some(2500.0)), s(1, Some(-500.0), Some(500.0)), s(2, Some(1250.0), None)];
        let t = tables(&seeds, 5000.0, 0.02, &["a".into(), "b".into()]);
        assert!(t.contains("| 2 | — | 1250.0 | — | — | — |\n"), "{t}");
        assert!(t.contains("| mean | — | 916.7 | 1500.0 | +100.0 % | +15.0 % |\n"), "{t}");
    }
}
