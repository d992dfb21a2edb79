//! The agents' value functions over epochs: the epoch means of Q(s, a) and V(s) on the training
//! batches (`charts/q_mean`, `charts/v_mean`), one line per seed, and a table of their last value and
//! range. The thesis's footnote to Fig. 12.7 reports Ant seeds "unstable with the value functions
//! oscillating wildly"; this is where a run of ours that does so shows it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use common::metrics::{Q_MEAN, V_MEAN};

use super::plots::Series;
use super::{Row, curve};
use crate::pipeline::{Pipeline, StageKind};

/// The stages that train an agent (a policy with its critics), in the pipeline's order.
fn agent_stages(pipeline: &Pipeline) -> Vec<String> {
    let trains_agent = |k: StageKind| !matches!(k, StageKind::Distill | StageKind::Profile);
    pipeline.stages().into_iter().filter(|s| trains_agent(s.kind) && s.task.is_none()).map(|s| s.name).collect()
}

/// `ROOT/values.svg` if any agent stage has logged its critics: (file, caption).
pub fn plot(
    root: &Path,
    seeds: &[u64],
    runs: &[BTreeMap<String, Vec<Row>>],
    pipeline: &Pipeline,
) -> Result<Option<(String, String)>> {
    let file = "values.svg";
    if !super::plots::svg(&root.join(file), "value functions over epochs", "epoch", &panels(seeds, runs, pipeline))? {
        let _ = std::fs::remove_file(root.join(file));
        return Ok(None);
    }
    let caption = format!(
        "Value functions: epoch means of Q(s, a) and V(s) on the training batches, one line per seed {seeds:?}"
    );
    Ok(Some((file.to_string(), caption)))
}

/// One panel per agent stage that has logged its critics: Q and V, a line per seed.
fn panels(seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>], pipeline: &Pipeline) -> Vec<(String, Vec<Series>)> {
    agent_stages(pipeline)
        .into_iter()
        .filter_map(|stage| {
            let mut series = Vec::new();
            for (seed, r) in seeds.iter().zip(runs) {
                let Some(rows) = r.get(&stage) else { continue };
                for (name, key) in [("Q", Q_MEAN), ("V", V_MEAN)] {
                    let c = curve(rows, key);
                    if !c.is_empty() {
                        series.push(Series { label: format!("{name}, seed {seed}"), per_seed: vec![c] });
                    }
                }
            }
            (!series.is_empty()).then(|| (format!("{stage}: epoch means of Q(s, a) and V(s)"), series))
        })
        .collect()
}

/// The largest drop of a curve from one epoch to the next (0 if it never falls): a smooth rise
/// keeps it small, an oscillating value function makes it large.
fn largest_fall(c: &[(f64, f64)]) -> f64 {
    c.windows(2).map(|w| w[0].1 - w[1].1).fold(0.0, f64::max)
}

/// Each seed's and agent stage's last Q and V epoch mean and their ranges over the epochs;
/// empty before any agent stage has logged.
pub fn table(seeds: &[u64], runs: &[BTreeMap<String, Vec<Row>>], pipeline: &Pipeline) -> String {
    let mut body = String::new();
    for stage in agent_stages(pipeline) {
        for (seed, r) in seeds.iter().zip(runs) {
            let Some(rows) = r.get(&stage) else { continue };
            let (q, v) = (curve(rows, Q_MEAN), curve(rows, V_MEAN));
            let (Some(last_q), Some(last_v)) = (q.last(), v.last()) else { continue };
            let range = |c: &[(f64, f64)]| {
                let (lo, hi) = common::stats::min_max(c.iter().map(|p| p.1)).unwrap_or((f64::NAN, f64::NAN));
                format!("{lo:.1}..{hi:.1}")
            };
            let cells = [
                seed.to_string(),
                stage.clone(),
                format!("{:.0}", last_q.0),
                format!("{:.1}", last_q.1),
                range(&q),
                format!("{:.1}", largest_fall(&q)),
                format!("{:.1}", last_v.1),
                range(&v),
            ];
            super::tables::row(&mut body, &cells);
        }
    }
    if body.is_empty() {
        return String::new();
    }
    let mut out = String::from("## Value functions over training\n\n");
    let _ = writeln!(
        out,
        "The epoch means of Q(s, a) and V(s) on the training batches (`{Q_MEAN}`, `{V_MEAN}`): their last \
         value, their range over the epochs and Q's largest fall from one epoch to the next (the plot `values.svg` draws them). The thesis reports two of \
         its five Ant seeds \"unstable with the value functions oscillating wildly\" (footnote to Fig. 12.7).\n"
    );
    super::tables::header(
        &mut out,
        &[
            "seed",
            "stage",
            "last epoch",
            "Q",
            "Q over the epochs",
            "Q's largest fall in an epoch",
            "V",
            "V over the epochs",
        ],
    );
    out.push_str(&body);
    out.push('\n');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_fall_is_the_biggest_drop_between_neighbouring_epochs() {
        assert_eq!(largest_fall(&[(1.0, 0.0), (2.0, 5.0), (3.0, 2.0), (4.0, 9.0), (5.0, 8.0)]), 3.0);
        assert_eq!(largest_fall(&[(1.0, 0.0), (2.0, 5.0)]), 0.0, "a rise never falls");
        assert_eq!(largest_fall(&[]), 0.0);
    }
}
