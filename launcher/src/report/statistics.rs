//! The report's statistics over seeds (`common::stats`, rliable's definitions): each agent's final
//! return as per-seed values, mean, 95 % percentile-bootstrap interval and interquartile mean; the
//! thesis's pairwise claims as its own % (the ratio of the means, as its tables compute it), the
//! per-seed % and the probability of improvement P(X > Y) with its interval; HERF's 25 tasks × seeds
//! with the stratified bootstrap (runs resampled within each task).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use common::stats::{self, Bootstrap, MIN_RUNS_FOR_IQM, REPS};

use super::SeedResults;
use super::over_seeds::{BOOTSTRAP_SEED, OverSeeds, interval, number};
use super::plots::Envelope;

/// What a quantity is, for the claims that pair them (the name is for the reader).
#[derive(Clone, PartialEq)]
enum Quantity {
    Diayn,
    Retrained,
    Curriculum,
    DistilledOnly,
    /// Fine-tuning of an agent (its name: diayn, retrain, curriculum, random) on the task.
    Finetune(String),
    /// HERF's mean over the tasks, of an agent.
    Herf(String),
}

/// One quantity over the seeds that have it: (seed, value).
struct Measured {
    what: Quantity,
    name: String,
    values: Vec<(u64, f64)>,
}

fn measured(what: Quantity, name: &str, seeds: &[SeedResults], f: impl Fn(&SeedResults) -> Option<f64>) -> Measured {
    Measured { what, name: name.into(), values: seeds.iter().filter_map(|s| Some((s.seed, f(s)?))).collect() }
}

impl Measured {
    fn runs(&self) -> Vec<f64> {
        self.values.iter().map(|(_, v)| *v).collect()
    }
}

/// The quantities the thesis compares, in the report's order.
fn quantities(seeds: &[SeedResults]) -> Vec<Measured> {
    let mut q = vec![
        measured(Quantity::Diayn, "DIAYN", seeds, |s| s.diayn),
        measured(Quantity::Retrained, "discriminator-retrained", seeds, |s| s.retrained),
        measured(Quantity::Curriculum, "curriculum", seeds, |s| s.curriculum),
        measured(Quantity::DistilledOnly, "distilled only (original disc.)", seeds, |s| s.distilled_original),
    ];
    let agents = |pick: &dyn Fn(&SeedResults) -> Vec<String>| {
        let mut a: Vec<String> = Vec::new();
        for agent in seeds.iter().flat_map(pick) {
            if !a.contains(&agent) {
                a.push(agent);
            }
        }
        a
    };
    for a in agents(&|s| s.finetune.iter().map(|f| f.agent.clone()).collect()) {
        let name = format!("finetune_{a} (final)");
        q.push(measured(Quantity::Finetune(a.clone()), &name, seeds, |s| {
            s.finetune.iter().find(|f| f.agent == a)?.last
        }));
    }
    for a in agents(&|s| s.herf.iter().map(|h| h.agent.clone()).collect()) {
        let name = format!("herf_{a} (final mean of the tasks)");
        q.push(measured(Quantity::Herf(a.clone()), &name, seeds, |s| s.herf.iter().find(|h| h.agent == a)?.last));
    }
    q.retain(|m| !m.values.is_empty());
    q
}

/// (claim, X, Y) as the thesis states them: the curriculum over the retrained and the
/// distilled-only agents, every pre-trained agent over the random one in fine-tuning and HERF;
/// and as the CLAD paper does: the curriculum (CLAD) over the retrained agent in fine-tuning
/// (its Fig. 3) and on HERF (its Fig. 1).
fn claims(q: &[Measured]) -> Vec<(String, usize, usize)> {
    let at = |what: &Quantity| q.iter().position(|m| m.what == *what);
    let mut out = Vec::new();
    let mut pair = |label: String, x: Option<usize>, y: Option<usize>| {
        if let (Some(x), Some(y)) = (x, y) {
            out.push((label, x, y));
        }
    };
    let curriculum = at(&Quantity::Curriculum);
    pair("curriculum > retrained (Fig. 12.4 / 12.7)".into(), curriculum, at(&Quantity::Retrained));
    pair("curriculum > distilled only (Fig. 12.5)".into(), curriculum, at(&Quantity::DistilledOnly));
    for (kind, figure) in [("finetune", "Fig. 3"), ("herf", "Fig. 1")] {
        let agent = |a: &str| match kind {
            "finetune" => at(&Quantity::Finetune(a.into())),
            _ => at(&Quantity::Herf(a.into())),
        };
        pair(format!("{kind}_curriculum > {kind}_retrain (paper {figure})"), agent("curriculum"), agent("retrain"));
    }
    let random = (at(&Quantity::Finetune("random".into())), at(&Quantity::Herf("random".into())));
    for (i, m) in q.iter().enumerate() {
        match &m.what {
            Quantity::Finetune(a) if a != "random" => {
                pair(format!("finetune_{a} > finetune_random"), Some(i), random.0)
            }
            Quantity::Herf(a) if a != "random" => pair(format!("herf_{a} > herf_random"), Some(i), random.1),
            _ => {}
        }
    }
    out
}

/// The thesis's % increase of X over Y from two values.
fn percent(x: f64, y: f64) -> String {
    if y == 0.0 { "—".into() } else { format!("{:+.1} %", stats::percent_increase(x, y)) }
}

/// The statistics section of the report (markdown); empty without any finished stage.
pub fn section(seeds: &[SeedResults]) -> String {
    let q = quantities(seeds);
    if q.is_empty() {
        return String::new();
    }
    let mut boot = OverSeeds::new();
    let mut out = String::from("## Over seeds: means, 95 % intervals, probabilities of improvement\n\n");
    let _ = writeln!(
        out,
        "rliable's estimators (Agarwal et al., NeurIPS 2021; `common::stats`, checked against PyPI \
         `rliable` 1.2.0): 95 % percentile-bootstrap intervals over seeds ({REPS} replications, seeded), \
         the interquartile mean from {MIN_RUNS_FOR_IQM} seeds on. With 2 or 3 seeds the 95 % interval of a \
         mean is their min..max (one seed drawn every time has a probability of 1/4 or 1/27, above 2.5 %).\n"
    );
    super::tables::header(&mut out, &["final return", "seeds", "per seed", "mean", "95 % interval", "IQM"]);
    for m in &q {
        let s = boot.summary(&m.runs());
        let per_seed: Vec<String> = m.values.iter().map(|(s, v)| format!("{s}: {v:.1}")).collect();
        let cells = [
            m.name.clone(),
            s.runs.to_string(),
            per_seed.join(", "),
            number(s.mean, 1),
            s.interval_cell(1, "— (1 seed)"),
            number(s.iqm, 1),
        ];
        super::tables::row(&mut out, &cells);
    }
    out.push('\n');
    let pairs = claims(&q);
    if !pairs.is_empty() {
        out.push_str(
            "The thesis's claims. Its % is the ratio of the means over the seeds both ran, as its tables \
             compute it; per seed: the same on each seed both ran. P(X > Y): the chance that a run of X \
             beats a run of Y (ties a half), over every run of each, with X's and Y's seeds resampled \
             independently.\n\n",
        );
        super::tables::header(
            &mut out,
            &["claim", "seeds", "thesis's % (ratio of means)", "per seed %", "P(X > Y)", "95 % interval"],
        );
        for (label, x, y) in pairs {
            let (mx, my) = (&q[x], &q[y]);
            let (cx, cy) = (mx.runs(), my.runs());
            // The seeds both ran: the per-seed % and the thesis's % (the ratio of their means; its
            // 5 seeds ran every stage).
            let by_seed: BTreeMap<u64, f64> = my.values.iter().copied().collect();
            let paired: Vec<(u64, f64, f64)> =
                mx.values.iter().filter_map(|(s, vx)| Some((*s, *vx, *by_seed.get(s)?))).collect();
            let per_seed: Vec<String> =
                paired.iter().map(|(s, vx, vy)| format!("{s}: {}", percent(*vx, *vy))).collect();
            let of_means =
                match (stats::average(paired.iter().map(|p| p.1)), stats::average(paired.iter().map(|p| p.2))) {
                    (Some(mx), Some(my)) => percent(mx, my),
                    _ => "—".into(),
                };
            let p = boot.improvement(&cx, &cy);
            let ci = if cx.len() >= 2 || cy.len() >= 2 { interval(p, 2) } else { "— (1 seed each)".into() };
            let seeds = format!("{} / {}", cx.len(), cy.len());
            let cells = [label, seeds, of_means, per_seed.join(", "), format!("{:.2}", p.point), ci];
            super::tables::row(&mut out, &cells);
        }
        out.push('\n');
    }
    out.push_str(&herf_section(seeds, &mut boot));
    out
}

/// HERF's final return per task, agents × (seeds × tasks), with the stratified bootstrap: the mean
/// and IQM over the task-runs, and P(agent > random) averaged over the tasks.
/// Per agent: one row per seed of every HERF task's final return.
type ScoresByAgent = BTreeMap<String, Vec<Vec<f64>>>;

/// HERF's final returns per agent (tasks in name order; a run missing a task is left out), and
/// the task names.
fn herf_scores(seeds: &[SeedResults]) -> Option<(Vec<String>, ScoresByAgent)> {
    let tasks: Vec<String> =
        seeds.iter().flat_map(|s| &s.herf).find(|h| !h.tasks.is_empty())?.tasks.keys().cloned().collect();
    let mut by_agent = ScoresByAgent::new();
    for h in seeds.iter().flat_map(|s| &s.herf) {
        if let Some(row) = tasks.iter().map(|t| h.tasks.get(t).copied()).collect::<Option<Vec<f64>>>() {
            by_agent.entry(h.agent.clone()).or_default().push(row);
        }
    }
    Some((tasks, by_agent))
}

fn herf_section(seeds: &[SeedResults], over_seeds: &mut OverSeeds) -> String {
    let boot = over_seeds.bootstrap();
    let Some((tasks, by_agent)) = herf_scores(seeds) else { return String::new() };
    let mut out = format!(
        "HERF's final return on each of its {} tasks, runs resampled within each task (the stratified \
         bootstrap rliable was made for); P(agent > random) is averaged over the tasks.\n\n",
        tasks.len()
    );
    super::tables::header(
        &mut out,
        &["HERF agent", "seeds", "mean", "95 % interval", "IQM", "95 % interval", "P(> random)", "95 % interval"],
    );
    let random = by_agent.get("random").cloned();
    for (agent, scores) in &by_agent {
        // One seed: nothing to resample within a task.
        let several = scores.len() >= 2;
        let show = |e, decimals| if several { interval(e, decimals) } else { "— (1 seed)".into() };
        let m = boot.estimate(scores, stats::mean);
        let i = boot.estimate(scores, stats::iqm);
        let (p, pci) = match (&random, agent.as_str()) {
            (Some(r), a) if a != "random" => {
                let e = boot.probability_of_improvement(scores, r);
                (format!("{:.2}", e.point), show(e, 2))
            }
            _ => ("—".into(), "—".into()),
        };
        let cells = [
            agent.clone(),
            scores.len().to_string(),
            format!("{:.1}", m.point),
            show(m, 1),
            format!("{:.1}", i.point),
            show(i, 1),
            p,
            pci,
        ];
        super::tables::row(&mut out, &cells);
    }
    out.push('\n');
    out
}

/// HERF's performance profiles: for each agent, the fraction of its task-runs whose final return
/// is above τ, with the stratified-bootstrap band, at `points` thresholds over the range of all
/// scores. (agent, [(τ, fraction, low, high)]).
pub fn herf_profiles(seeds: &[SeedResults], points: usize) -> Vec<(String, Envelope)> {
    let Some((_, by_agent)) = herf_scores(seeds) else { return Vec::new() };
    let all = by_agent.values().flatten().flatten().copied();
    let Some((lo, hi)) = stats::min_max(all).filter(|_| points >= 2) else { return Vec::new() };
    let taus: Vec<f64> = (0..points).map(|k| lo + (hi - lo) * k as f64 / (points - 1) as f64).collect();
    let mut boot = Bootstrap::new(BOOTSTRAP_SEED, REPS / 10);
    by_agent
        .into_iter()
        .map(|(agent, scores)| {
            let e = boot.estimate_all(&scores, |s| stats::performance_profile(s, &taus));
            (agent, taus.iter().zip(e).map(|(t, e)| (*t, e.point, e.low, e.high)).collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Benchmarked, Finetuned};

    fn seed(seed: u64, retrained: f64, curriculum: f64, herf: [(&str, [f64; 2]); 2]) -> SeedResults {
        SeedResults {
            seed,
            retrained: Some(retrained),
            curriculum: Some(curriculum),
            finetune: vec![
                Finetuned { agent: "curriculum".into(), last: Some(curriculum * 2.0), ..Default::default() },
                Finetuned { agent: "random".into(), last: Some(retrained * 2.0), ..Default::default() },
            ],
            herf: herf
                .iter()
                .map(|(a, t)| Benchmarked {
                    agent: a.to_string(),
                    last: Some((t[0] + t[1]) / 2.0),
                    tasks: BTreeMap::from([("hop-60".into(), t[0]), ("run+2".into(), t[1])]),
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn section_from_fixed_numbers() {
        let seeds = [
            seed(0, 2000.0, 2500.0, [("curriculum", [10.0, 30.0]), ("random", [5.0, 20.0])]),
            seed(1, 1000.0, 1500.0, [("curriculum", [12.0, 10.0]), ("random", [6.0, 40.0])]),
            seed(2, 3000.0, 2000.0, [("curriculum", [14.0, 50.0]), ("random", [4.0, 30.0])]),
            seed(3, 1500.0, 3000.0, [("curriculum", [16.0, 20.0]), ("random", [8.0, 10.0])]),
        ];
        let t = section(&seeds);
        assert_eq!(t, section(&seeds), "seeded: the same report twice");
        // Four seeds: the IQM is the mean of the middle two (2000, 2500).
        assert!(t.contains("| curriculum | 4 | 0: 2500.0, 1: 1500.0, 2: 2000.0, 3: 3000.0 | 2250.0 | ["), "{t}");
        assert!(t.contains(" | 2250.0 |\n"), "{t}");
        // Means 2250 vs 1875: +20.0 %; seed 2 went the other way. 9 of the 16 pairs favour the
        // curriculum and 3 are ties (1500, 2000, 3000 in both): (9 + 1.5) / 16 = 0.66.
        assert!(
            t.contains(
                "| curriculum > retrained (Fig. 12.4 / 12.7) | 4 / 4 | +20.0 % | 0: +25.0 %, 1: +50.0 %, 2: -33.3 %, 3: +100.0 % | 0.66 | ["
            ),
            "{t}"
        );
        assert!(t.contains("| finetune_curriculum > finetune_random | 4 / 4 | +20.0 % |"), "{t}");
        assert!(!t.contains("distilled only"), "no distilled-only stage ran: {t}");
        // HERF: curriculum's 8 task-runs have mean 20.25; P(> random): hop-60 every pair (1.0), run+2
        // 7 of 16 pairs above and 3 ties: 8.5/16; mean (1 + 0.53125) / 2 = 0.77.
        assert!(t.contains("| curriculum | 4 | 20.2 | ["), "{t}");
        assert!(t.contains("| 0.77 | ["), "{t}");
        assert!(t.contains("| random | 4 | 15.4 | ["), "{t}");
        let p = herf_profiles(&seeds, 3);
        assert_eq!(p.len(), 2);
        // τ = 4 (the lowest score), 27, 50: curriculum has 8, 2 (30, 50) and 0 of 8 task-runs above.
        let fractions: Vec<(f64, f64)> = p[0].1.iter().map(|(t, f, _, _)| (*t, *f)).collect();
        assert_eq!((p[0].0.as_str(), fractions), ("curriculum", vec![(4.0, 1.0), (27.0, 0.25), (50.0, 0.0)]));
    }

    #[test]
    fn the_papers_claim_pairs_the_curriculum_with_the_retrained_agent() {
        let seeds = [
            seed(0, 2000.0, 2500.0, [("curriculum", [10.0, 30.0]), ("retrain", [5.0, 20.0])]),
            seed(1, 1000.0, 1500.0, [("curriculum", [12.0, 10.0]), ("retrain", [6.0, 40.0])]),
        ];
        let t = section(&seeds);
        // Task means: curriculum 20, 11; retrained 12.5, 23. Of the means 15.5 / 17.75: -12.7 %;
        // per seed +60.0 %, -52.2 %; of the 4 pairs only 20 > 12.5 favours the curriculum: 0.25.
        let row =
            "| herf_curriculum > herf_retrain (paper Fig. 1) | 2 / 2 | -12.7 % | 0: +60.0 %, 1: -52.2 % | 0.25 | [";
        assert!(t.contains(row), "{t}");
        assert!(!t.contains("finetune_curriculum > finetune_retrain"), "no retrained agent was fine-tuned: {t}");
    }

    #[test]
    fn the_thesis_percent_compares_the_seeds_both_ran() {
        // Seed 1 has no distilled-only stage yet: the ratio of the means is seed 0's alone
        // (2500 vs 2000: +25 %), not 2000 over the mean of both curricula (1750 / 2000).
        let mut seeds = [
            seed(0, 2000.0, 2500.0, [("curriculum", [1.0, 2.0]), ("random", [0.0, 1.0])]),
            seed(1, 1000.0, 1000.0, [("curriculum", [1.0, 2.0]), ("random", [0.0, 1.0])]),
        ];
        seeds[0].distilled_original = Some(2000.0);
        let t = section(&seeds);
        assert!(t.contains("| curriculum > distilled only (Fig. 12.5) | 2 / 1 | +25.0 % | 0: +25.0 % | "), "{t}");
        assert!(
            t.contains("| curriculum > retrained (Fig. 12.4 / 12.7) | 2 / 2 | +16.7 % | 0: +25.0 %, 1: +0.0 % | "),
            "{t}"
        );
    }

    #[test]
    fn one_seed_says_so() {
        let t = section(&[seed(0, 2000.0, 2500.0, [("curriculum", [1.0, 2.0]), ("random", [0.0, 1.0])])]);
        assert!(t.contains("| curriculum | 1 | 0: 2500.0 | 2500.0 | — (1 seed) | — |\n"), "{t}");
        assert!(t.contains("| +25.0 % | 0: +25.0 % | 1.00 | — (1 seed each) |\n"), "{t}");
        assert!(t.contains("| curriculum | 1 | 1.5 | — (1 seed) | 1.5 | — (1 seed) | 1.00 | — (1 seed) |\n"), "{t}");
        assert_eq!(section(&[]), "");
    }
}
