//! `common::stats` beside PyPI `rliable` 1.2.0 (the reference implementation of Agarwal et al.,
//! NeurIPS 2021) on the same fixed scores: 5 seeds × 25 tasks (HERF's shape) and 10 seeds × 1 task
//! (a per-seed table). Point estimates agree exactly (to float rounding); the 95 % intervals,
//! each from its own random draws, within bootstrap noise: 5 % of the interval's width, ours from
//! 50 000 replications and rliable's from 5 000 (its probability of improvement calls scipy once
//! per task and replication: 50 000 took over 15 minutes), so about 5 standard errors. The
//! probability of improvement's interval is compared on the single task only (on 25 tasks 5 000
//! replications of rliable's take minutes); its point estimate on both.

use std::process::Command;

use common::stats::{self, Bootstrap, Estimate, REPS};
use integration_tests::scratch_dir;
use serde_json::{Value, json};

const RLIABLE: &str = r#"
import json, sys
import numpy as np
from rliable import library as rly, metrics

d = json.load(open(sys.argv[1]))
rs = lambda: np.random.RandomState(0)
out = {}
for name in ["herf_x", "single_x"]:
    x = np.array(d[name])
    y = np.array(d[name.replace("_x", "_y")])
    f = lambda s: np.array([metrics.aggregate_mean(s), metrics.aggregate_iqm(s)])
    point, ci = rly.get_interval_estimates({"x": x}, f, reps=d["reps"], random_state=rs())
    p = metrics.probability_of_improvement(x, y)
    pci = [None, None]
    if x.shape[1] == 1:
        _, pci = rly.get_interval_estimates({"xy": [x, y]}, metrics.probability_of_improvement,
                                            reps=d["reps"], random_state=rs())
        pci = [float(v) for v in np.ravel(pci["xy"])]
    taus = np.array(d["taus"])
    # What rly.create_performance_profile does (its run-score profile), seeded: it has no
    # random_state, so its interval would change from run to run.
    prof, prof_ci = rly.get_interval_estimates({"x": x}, lambda s: rly.score_distributions(s, taus),
                                               reps=d["reps"], random_state=rs())
    out[name] = {
        "mean": [point["x"][0], ci["x"][0][0], ci["x"][1][0]],
        "iqm": [point["x"][1], ci["x"][0][1], ci["x"][1][1]],
        "poi": [float(p)] + pci,
        "profile": [list(map(float, prof["x"])), list(map(float, prof_ci["x"][0])), list(map(float, prof_ci["x"][1]))],
    }
print(json.dumps(out))
"#;

/// Fixed, irregular scores: a task-dependent level, a seed-dependent spread and a few outliers.
fn scores(seeds: usize, tasks: usize, shift: f64) -> Vec<Vec<f64>> {
    (0..seeds)
        .map(|s| {
            (0..tasks)
                .map(|t| {
                    let wobble = ((s * 7 + t * 13) % 11) as f64 - 5.0;
                    let outlier = if (s + 2 * t) % 9 == 0 { 400.0 } else { 0.0 };
                    100.0 + 40.0 * (t % 5) as f64 + 25.0 * wobble + shift * (s as f64 + 1.0) + outlier
                })
                .collect()
        })
        .collect()
}

/// `atom`: the statistic's resolution (a fraction of n scores moves in steps of 1/n; a bound may
/// fall one step apart).
fn close(what: &str, ours: Estimate, theirs: &Value, atom: f64) {
    let t: Vec<f64> = theirs.as_array().unwrap().iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect();
    assert!((ours.point - t[0]).abs() < 1e-9 * t[0].abs().max(1.0), "{what}: point {} vs rliable {}", ours.point, t[0]);
    if t[1].is_nan() {
        return;
    }
    let width = (t[2] - t[1]).max(1e-12);
    for (bound, o, r) in [("low", ours.low, t[1]), ("high", ours.high, t[2])] {
        let tolerance = (0.05 * width).max(atom + 1e-12);
        assert!((o - r).abs() <= tolerance, "{what}: {bound} {o} vs rliable {r} (width {width})");
    }
}

#[test]
fn interval_estimates_match_rliable() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let taus = [100.0, 150.0, 200.0, 300.0, 450.0];
    let data = json!({
        "herf_x": scores(5, 25, 10.0), "herf_y": scores(5, 25, -5.0),
        "single_x": scores(10, 1, 30.0), "single_y": scores(10, 1, 0.0),
        "taus": taus, "reps": 5000,
    });
    let dir = scratch_dir("stats-rliable");
    let path = dir.join("scores.json");
    std::fs::write(&path, data.to_string()).unwrap();
    let out = Command::new(&python).arg("-c").arg(RLIABLE).arg(&path).output().expect("python3 runs");
    assert!(out.status.success(), "rliable (scripts/setup.sh installs it): {}", String::from_utf8_lossy(&out.stderr));
    let theirs: Value = serde_json::from_slice(&out.stdout).unwrap();
    for name in ["herf_x", "single_x"] {
        let x: Vec<Vec<f64>> = serde_json::from_value(data[name].clone()).unwrap();
        let y: Vec<Vec<f64>> = serde_json::from_value(data[name.replace("_x", "_y")].clone()).unwrap();
        let r = &theirs[name];
        let mut boot = Bootstrap::new(0, REPS);
        let (runs, tasks) = (x.len() as f64, x[0].len() as f64);
        close(&format!("{name} mean"), boot.estimate(&x, stats::mean), &r["mean"], 0.0);
        close(&format!("{name} IQM"), boot.estimate(&x, stats::iqm), &r["iqm"], 0.0);
        let poi = boot.probability_of_improvement(&x, &y);
        close(&format!("{name} P(X > Y)"), poi, &r["poi"], 0.5 / (runs * runs * tasks));
        let profile = boot.estimate_all(&x, |s| stats::performance_profile(s, &taus));
        for (i, p) in profile.into_iter().enumerate() {
            let t = json!([r["profile"][0][i], r["profile"][1][i], r["profile"][2][i]]);
            close(&format!("{name} profile at τ = {}", taus[i]), p, &t, 1.0 / (runs * tasks));
        }
    }
}
