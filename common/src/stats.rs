//! Interval estimates over seeds, as rliable (Agarwal et al., "Deep RL at the Edge of the
//! Statistical Precipice", NeurIPS 2021; PyPI `rliable` 1.2.0) defines them: the mean and the
//! interquartile mean of runs × tasks scores, the probability of improvement P(X > Y), the
//! run-score performance profile, and 95 % percentile intervals from the stratified bootstrap
//! (runs resampled with replacement within each task). Seeded and reproducible; the numbers match
//! rliable's point estimates exactly and its intervals within bootstrap noise (tests/tests/stats.rs).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Scores as rliable lays them out: one row per run (seed), one column per task.
pub type Scores = [Vec<f64>];

/// rliable's default number of bootstrap replications.
pub const REPS: usize = 50_000;

/// Fewer runs than this and the interquartile mean is not reported: with 4 runs it is the mean of
/// the middle two (scipy's `trim_mean(…, 0.25)` drops ⌊n/4⌋ from each end).
pub const MIN_RUNS_FOR_IQM: usize = 4;

/// The plain mean of the values; None for none.
pub fn average(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.into_iter().fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The smallest and the largest of the values (the band drawn for fewer seeds than an interval
/// needs); None for none.
pub fn min_max(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |range, v| match range {
        None => Some((v, v)),
        Some((lo, hi)) => Some((f64::min(lo, v), f64::max(hi, v))),
    })
}

/// The % increase of x over y as the thesis's tables compute it (they divide by |y|).
pub fn percent_increase(x: f64, y: f64) -> f64 {
    100.0 * (x - y) / y.abs()
}

/// Mean over tasks of each task's mean over runs (`rliable.metrics.aggregate_mean`).
pub fn mean(scores: &Scores) -> f64 {
    let tasks = tasks(scores);
    (0..tasks).map(|t| scores.iter().map(|r| r[t]).sum::<f64>() / scores.len() as f64).sum::<f64>() / tasks as f64
}

/// The mean of the middle half of all runs × tasks scores (`rliable.metrics.aggregate_iqm`:
/// scipy's `trim_mean(scores, 0.25, axis=None)`, which drops ⌊n/4⌋ scores from each end).
pub fn iqm(scores: &Scores) -> f64 {
    let mut all: Vec<f64> = scores.iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    let cut = all.len() / 4;
    let middle = &all[cut..all.len() - cut];
    middle.iter().sum::<f64>() / middle.len() as f64
}

/// P(X > Y) averaged over tasks, ties counting a half (`rliable.metrics.probability_of_improvement`:
/// the Mann-Whitney U statistic over the m·n pairs of each task).
pub fn probability_of_improvement(x: &Scores, y: &Scores) -> f64 {
    let tasks = tasks(x);
    assert_eq!(tasks, self::tasks(y), "X and Y have different tasks");
    let pairs = (x.len() * y.len()) as f64;
    let task_probability = |t: usize| {
        let u: f64 = x
            .iter()
            .flat_map(|a| {
                y.iter().map(move |b| match a[t].total_cmp(&b[t]) {
                    std::cmp::Ordering::Greater => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Less => 0.0,
                })
            })
            .sum();
        u / pairs
    };
    (0..tasks).map(task_probability).sum::<f64>() / tasks as f64
}

/// The run-score distribution at each threshold: the fraction of all runs × tasks scores above τ
/// (rliable's performance profile, `profile_type = "run"`).
pub fn performance_profile(scores: &Scores, taus: &[f64]) -> Vec<f64> {
    let n = scores.iter().map(Vec::len).sum::<usize>() as f64;
    taus.iter().map(|tau| scores.iter().flatten().filter(|s| *s > tau).count() as f64 / n).collect()
}

/// A point estimate and its 95 % percentile-bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub point: f64,
    pub low: f64,
    pub high: f64,
}

/// The stratified bootstrap: each replication draws, for every task apart, as many runs as there
/// are with replacement; `statistic` of the replications' 2.5th and 97.5th percentiles (numpy's
/// linear interpolation, as arch's `conf_int(method = "percentile")` takes them).
pub struct Bootstrap {
    rng: ChaCha8Rng,
    reps: usize,
}

impl Bootstrap {
    pub fn new(seed: u64, reps: usize) -> Self {
        Bootstrap { rng: ChaCha8Rng::seed_from_u64(seed), reps }
    }

    /// `statistic` of `scores` with its interval.
    pub fn estimate(&mut self, scores: &Scores, statistic: impl Fn(&Scores) -> f64) -> Estimate {
        self.estimate_all(scores, |s| vec![statistic(s)])[0]
    }

    /// Several statistics of one resampling each (e.g. a performance profile's points), each with
    /// its interval.
    pub fn estimate_all(&mut self, scores: &Scores, statistic: impl Fn(&Scores) -> Vec<f64>) -> Vec<Estimate> {
        let points = statistic(scores);
        let mut replicate = scores.to_vec();
        let mut draws: Vec<Vec<f64>> = vec![Vec::with_capacity(self.reps); points.len()];
        for _ in 0..self.reps {
            resample(scores, &mut replicate, &mut self.rng);
            for (d, v) in draws.iter_mut().zip(statistic(&replicate)) {
                d.push(v);
            }
        }
        points.into_iter().zip(draws).map(|(point, d)| interval(point, d)).collect()
    }

    /// P(X > Y) with its interval, X and Y resampled independently (rliable's
    /// `StratifiedIndependentBootstrap`).
    pub fn probability_of_improvement(&mut self, x: &Scores, y: &Scores) -> Estimate {
        let point = probability_of_improvement(x, y);
        let (mut rx, mut ry) = (x.to_vec(), y.to_vec());
        let mut draws = Vec::with_capacity(self.reps);
        for _ in 0..self.reps {
            resample(x, &mut rx, &mut self.rng);
            resample(y, &mut ry, &mut self.rng);
            draws.push(probability_of_improvement(&rx, &ry));
        }
        interval(point, draws)
    }
}

fn tasks(scores: &Scores) -> usize {
    let tasks = scores.first().map_or(0, Vec::len);
    assert!(tasks > 0 && scores.iter().all(|r| r.len() == tasks), "scores must be runs × tasks, none empty");
    tasks
}

/// One stratified replication of `scores` into `out` (same shape).
fn resample(scores: &Scores, out: &mut [Vec<f64>], rng: &mut ChaCha8Rng) {
    for t in 0..tasks(scores) {
        for row in out.iter_mut() {
            row[t] = scores[rng.random_range(0..scores.len())][t];
        }
    }
}

fn interval(point: f64, mut draws: Vec<f64>) -> Estimate {
    draws.sort_by(f64::total_cmp);
    Estimate { point, low: percentile(&draws, 2.5), high: percentile(&draws, 97.5) }
}

/// numpy's default (linear) percentile of sorted values.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    let pos = q / 100.0 * (sorted.len() - 1) as f64;
    let (lo, frac) = (pos.floor() as usize, pos - pos.floor());
    match sorted.get(lo + 1) {
        Some(next) => sorted[lo] + frac * (next - sorted[lo]),
        None => sorted[lo],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(values: &[f64]) -> Vec<Vec<f64>> {
        values.iter().map(|v| vec![*v]).collect()
    }

    #[test]
    fn point_estimates_by_hand() {
        let s = vec![vec![1.0, 2.0], vec![3.0, 4.0], vec![5.0, 7.0]];
        assert_eq!(mean(&s), 22.0 / 6.0);
        // Six scores: ⌊6/4⌋ = 1 dropped at each end, the mean of 2, 3, 4, 5.
        assert_eq!(iqm(&s), 3.5);
        let y = vec![vec![0.0, 2.0], vec![4.0, 1.0], vec![2.0, 3.0]];
        // Task 0: 1 > 0; 3 > 0, 2; 5 > 0, 4, 2: 6 of 9 pairs. Task 1: 2 > 1 and 2 = 2 (a half);
        // 4 and 7 above all three: 7.5 of 9. The mean: 13.5 / 18 (rliable gives 0.75 too).
        assert_eq!(probability_of_improvement(&s, &y), 0.75);
        assert_eq!(probability_of_improvement(&s, &s), 0.5);
        assert_eq!(performance_profile(&s, &[0.0, 3.0, 7.0]), vec![1.0, 0.5, 0.0]);
    }

    #[test]
    fn descriptors_by_hand() {
        assert_eq!(average([1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(average([]), None);
        assert_eq!(min_max([3.0, -1.0, 2.0]), Some((-1.0, 3.0)));
        assert_eq!(min_max([5.0]), Some((5.0, 5.0)));
        assert_eq!(min_max([]), None);
        // A rise from a negative value is an increase: the thesis divides by |y|.
        assert_eq!(percent_increase(150.0, 100.0), 50.0);
        assert_eq!(percent_increase(-50.0, -100.0), 50.0);
    }

    #[test]
    fn bootstrap_is_seeded_and_brackets_the_point() {
        let s = runs(&[1.0, 4.0, 2.0, 8.0, 5.0]);
        let a = Bootstrap::new(7, 2000).estimate(&s, mean);
        let b = Bootstrap::new(7, 2000).estimate(&s, mean);
        assert_eq!(a, b);
        assert_eq!(a.point, 4.0);
        assert!(a.low < a.point && a.point < a.high && a.low >= 1.0 && a.high <= 8.0, "{a:?}");
        // One run has no spread to resample.
        let one = Bootstrap::new(7, 100).estimate(&runs(&[3.0]), mean);
        assert_eq!((one.low, one.point, one.high), (3.0, 3.0, 3.0));
    }

    #[test]
    fn percentile_interpolates_as_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((percentile(&v, 2.5) - 1.1).abs() < 1e-12);
        assert!((percentile(&v, 97.5) - 4.9).abs() < 1e-12);
        assert_eq!(percentile(&v, 50.0), 3.0);
        assert_eq!(percentile(&[2.0], 97.5), 2.0);
    }
}
