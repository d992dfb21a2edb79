//! Statistics over seeds for every table that has them (the pipeline report, `sweep`,
//! `bench-learning`), with rliable's estimators (`common::stats`): one value per run; the mean,
//! its 95 % percentile-bootstrap interval from 2 runs on, the interquartile mean from
//! `MIN_RUNS_FOR_IQM` on, and the probability of improvement. The bootstrap is seeded, so the same
//! runs give the same table.

use common::stats::{self, Bootstrap, Estimate, MIN_RUNS_FOR_IQM, REPS};

/// Every interval of a table comes from this seed.
pub const BOOTSTRAP_SEED: u64 = 0;

/// A table's bootstrap: its rows draw from one seeded stream, in order.
pub struct OverSeeds {
    boot: Bootstrap,
}

/// One quantity over its runs.
pub struct Summary {
    pub runs: usize,
    pub mean: Option<f64>,
    /// From 2 runs on.
    interval: Option<Estimate>,
    /// From `MIN_RUNS_FOR_IQM` runs on.
    pub iqm: Option<f64>,
}

impl OverSeeds {
    pub fn new() -> Self {
        OverSeeds { boot: Bootstrap::new(BOOTSTRAP_SEED, REPS) }
    }

    /// The summary of one value per run.
    pub fn summary(&mut self, values: &[f64]) -> Summary {
        let scores: Vec<Vec<f64>> = values.iter().map(|&v| vec![v]).collect();
        Summary {
            runs: values.len(),
            mean: (!values.is_empty()).then(|| stats::mean(&scores)),
            interval: (values.len() >= 2).then(|| self.boot.estimate(&scores, stats::mean)),
            iqm: (values.len() >= MIN_RUNS_FOR_IQM).then(|| stats::iqm(&scores)),
        }
    }

    /// P(X > Y) over one value per run of each, with its interval.
    pub fn improvement(&mut self, x: &[f64], y: &[f64]) -> Estimate {
        let column = |v: &[f64]| -> Vec<Vec<f64>> { v.iter().map(|&v| vec![v]).collect() };
        self.boot.probability_of_improvement(&column(x), &column(y))
    }

    /// The bootstrap itself, for runs of several values (HERF's tasks: the stratified bootstrap).
    pub fn bootstrap(&mut self) -> &mut Bootstrap {
        &mut self.boot
    }
}

/// `[low, high]` with `decimals` decimals.
pub fn interval(e: Estimate, decimals: usize) -> String {
    format!("[{:.decimals$}, {:.decimals$}]", e.low, e.high)
}

/// A number with `decimals` decimals, or "—".
pub fn number(v: Option<f64>, decimals: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.decimals$}"))
}

impl Summary {
    /// The interval, or `alone` where there are fewer than 2 runs.
    pub fn interval_cell(&self, decimals: usize, alone: &str) -> String {
        self.interval.map_or(alone.into(), |e| interval(e, decimals))
    }
}
