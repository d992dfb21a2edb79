//! `launcher bench-learning`: how fast SAC learns, over seeds, beside a peer's own code.
//!
//! It runs one experiment config (mode `sac`) for every seed as inline runs, up to `--jobs` at once,
//! into `OUT/runs/<label>/seed<S>/` (a finished run is reused; an unfinished one is moved aside to
//! `seed<S>.incomplete-<unix time>` and run again), takes a peer's per-episode CSVs
//! (`step,episodic_return,seconds`, as `scripts/peers/cleanrl_sac.sh` writes them) into
//! `OUT/peers/<label>/seed<S>.csv`, and writes from everything under OUT a table
//! (`OUT/README.md`) and the training-return curves (`OUT/curves.svg`: mean and min/max over seeds
//! per bin of 1/20 of the steps, 5000 at 100 k). Training return = the undiscounted return of each finished training episode.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use common::stats::{self, average as mean};
use serde_json::Value;

use crate::report::over_seeds::{OverSeeds, interval, number};
use crate::report::{Series, svg};
use crate::tools::plot::parse_metrics;

/// The x resolution of the curves and of the table's "return at N steps": 1/20 of the longest
/// run, in whole thousands.
fn bin_of(arms: &[Arm]) -> u64 {
    let steps = arms.iter().flat_map(|a| a.seeds.iter().map(|s| s.steps)).max().unwrap_or(0);
    (steps / 20 / 1000).max(1) * 1000
}
/// The table's headline: mean return of each seed's last this many training episodes.
const LAST_EPISODES: usize = 10;

/// One seed's training: every finished episode as (env steps at its end, return), and wall-clock.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedCurve {
    seed: u64,
    episodes: Vec<(u64, f64)>,
    steps: u64,
    wall_s: f64,
}

impl SeedCurve {
    /// Mean return of the episodes ending in (end − bin, end].
    fn at(&self, end: u64, bin: u64) -> Option<f64> {
        mean(self.episodes.iter().filter(|(s, _)| *s > end.saturating_sub(bin) && *s <= end).map(|e| e.1))
    }

    fn last(&self, n: usize) -> Option<f64> {
        mean(self.episodes.iter().rev().take(n).map(|e| e.1))
    }

    /// The first `steps` env steps only; the wall-clock of the whole run no longer applies.
    fn truncate(&mut self, steps: u64) {
        if self.steps > steps {
            self.episodes.retain(|e| e.0 <= steps);
            self.steps = steps;
            self.wall_s = f64::NAN;
        }
    }

    fn binned(&self, bin: u64) -> Vec<(f64, f64)> {
        (1..=self.steps / bin).filter_map(|b| Some(((b * bin) as f64, self.at(b * bin, bin)?))).collect()
    }
}

/// An arm of the comparison: ours (a config) or a peer, over seeds.
#[derive(Clone, Debug)]
pub struct Arm {
    label: String,
    peer: bool,
    seeds: Vec<SeedCurve>,
}

fn seed_of(name: &str, prefix: &str) -> Option<u64> {
    name.strip_prefix(prefix)?.trim_end_matches(".csv").parse().ok()
}

/// A finished run's episodes from `metrics.jsonl` (`charts/episode_returns` per epoch; older
/// runs with one episode per epoch: `charts/episodic_return`).
pub fn read_run(dir: &Path, seed: u64) -> Result<SeedCurve> {
    let path = dir.join(learner::run_dir::METRICS_FILE);
    let text = common::files::read_text(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    let rows = parse_metrics(&text, &path)?;
    let mut episodes = Vec::new();
    for row in &rows {
        let steps = row.get("env_steps").and_then(Value::as_u64).unwrap_or(0);
        match row.get(common::metrics::EPISODE_RETURNS).and_then(Value::as_array) {
            Some(list) => episodes.extend(list.iter().filter_map(Value::as_f64).map(|r| (steps, r))),
            None => match (
                row.get(common::metrics::EPISODES).and_then(Value::as_u64),
                row.get(common::metrics::EPISODIC_RETURN),
            ) {
                (Some(1), Some(r)) => episodes.extend(r.as_f64().map(|r| (steps, r))),
                (Some(0), _) | (None, _) => {}
                (Some(n), _) => bail!("{}: {n} episodes in one epoch but no charts/episode_returns", path.display()),
            },
        }
    }
    let last = rows.last();
    Ok(SeedCurve {
        seed,
        episodes,
        steps: last.and_then(|r| r.get("env_steps")).and_then(Value::as_u64).unwrap_or(0),
        wall_s: last.and_then(|r| r.get(common::metrics::WALL_S)).and_then(Value::as_f64).unwrap_or(f64::NAN),
    })
}

/// A peer's CSV: a header, then `step,episodic_return,seconds` per finished episode.
pub fn read_peer_csv(path: &Path, seed: u64) -> Result<SeedCurve> {
    let text = common::files::read_text(path).with_context(|| format!("{}: cannot read", path.display()))?;
    parse_peer_csv(&text, path, seed)
}

/// `read_peer_csv` of text already read from `path` (named in errors).
fn parse_peer_csv(text: &str, path: &Path, seed: u64) -> Result<SeedCurve> {
    let mut episodes = Vec::new();
    let mut wall_s = f64::NAN;
    for (i, line) in text.lines().enumerate().skip(1) {
        let bad = || format!("{}: line {} is not step,episodic_return,seconds", path.display(), i + 1);
        let mut f = line.split(',');
        let (Some(step), Some(ret), Some(secs), None) = (f.next(), f.next(), f.next(), f.next()) else { bail!(bad()) };
        let step: u64 = step.trim().parse().with_context(bad)?;
        let ret: f64 = ret.trim().parse().with_context(bad)?;
        wall_s = secs.trim().parse().with_context(bad)?;
        // Parseable but damaged: a return that is no number, an episode that ends before the last.
        if !ret.is_finite() {
            bail!("{}: line {}: episodic return {ret} is not finite", path.display(), i + 1);
        }
        if let Some(&(prev, _)) = episodes.last()
            && step < prev
        {
            bail!("{}: line {}: step {step} comes after step {prev}", path.display(), i + 1);
        }
        episodes.push((step, ret));
    }
    if episodes.is_empty() {
        bail!("{}: no episodes", path.display());
    }
    let steps = episodes.last().map(|e| e.0).unwrap_or(0);
    Ok(SeedCurve { seed, episodes, steps, wall_s })
}

/// Every arm under `out`: `runs/<label>/seed<S>/` with a summary (finished), `peers/<label>/seed<S>.csv`.
pub fn read_arms(out: &Path) -> Result<Vec<Arm>> {
    let mut arms = Vec::new();
    for (sub, peer) in [("peers", true), ("runs", false)] {
        let Ok(labels) = std::fs::read_dir(out.join(sub)) else { continue };
        let mut labels: Vec<PathBuf> = labels.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
        labels.sort();
        for dir in labels {
            let label = dir.file_name().unwrap_or_default().to_string_lossy().into_owned();
            let mut seeds = Vec::new();
            let mut entries: Vec<PathBuf> = std::fs::read_dir(&dir)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
            entries.sort();
            for p in entries {
                let name = p.file_name().unwrap_or_default().to_string_lossy().into_owned();
                let Some(seed) = seed_of(&name, "seed") else { continue };
                if peer {
                    seeds.push(read_peer_csv(&p, seed)?);
                } else if learner::run_dir::ended(&p, None) == Some(learner::run_dir::Status::Finished) {
                    seeds.push(read_run(&p, seed)?);
                }
            }
            seeds.sort_by_key(|s| s.seed);
            if !seeds.is_empty() {
                arms.push(Arm { label, peer, seeds });
            }
        }
    }
    Ok(arms)
}

fn cell(v: Option<f64>) -> String {
    number(v, 0)
}

/// The table: per arm and seed count, mean over seeds of the return near 25/50/100 % of the
/// steps and of the last episodes (with min..max over seeds), the ratio to `reference`, and time.
pub fn table(arms: &[Arm], reference: Option<&str>) -> String {
    let steps = arms.iter().flat_map(|a| a.seeds.iter().map(|s| s.steps)).max().unwrap_or(0);
    let bin = bin_of(arms);
    let marks: Vec<u64> = [4, 2, 1].iter().map(|d| (steps / d / bin * bin).max(bin)).collect();
    // Each seed's mean of its last episodes: the headline and the statistics' one run each.
    let lasts = |a: &Arm| -> Vec<f64> { a.seeds.iter().filter_map(|s| s.last(LAST_EPISODES)).collect() };
    let last = |a: &Arm| mean(lasts(a));
    let reference_arm = reference.and_then(|r| arms.iter().find(|a| a.label == r));
    let reference = reference_arm.and_then(last);
    // rliable's estimators over seeds (common::stats), seeded: the same runs give the same table.
    let mut boot = OverSeeds::new();
    let mut t = String::new();
    let at_marks =
        format!("return at {}", marks.iter().map(|m| format!("{} k", m / 1000)).collect::<Vec<_>>().join(" / "));
    let last_column = format!("last {LAST_EPISODES} episodes: mean (min..max over seeds)");
    let names = [
        "arm",
        "seeds",
        &at_marks,
        &last_column,
        "95 % interval",
        "ratio",
        "P(arm > reference) [95 % interval]",
        "min per run",
        "env steps/s",
    ];
    crate::report::header(&mut t, &names);
    for a in arms {
        let at: Vec<String> = marks.iter().map(|&m| cell(mean(a.seeds.iter().filter_map(|s| s.at(m, bin))))).collect();
        let scores = lasts(a);
        let range = stats::min_max(scores.iter().copied());
        let ratio = match (last(a), reference) {
            (Some(x), Some(r)) if r != 0.0 => format!("{:.2}×", x / r),
            _ => "—".into(),
        };
        let spread = boot.summary(&scores).interval_cell(0, "—");
        let improvement = match reference_arm.map(lasts) {
            Some(r) if !r.is_empty() && !scores.is_empty() && reference_arm.map(|r| &r.label) != Some(&a.label) => {
                let e = boot.improvement(&scores, &r);
                if scores.len() + r.len() > 2 {
                    format!("{:.2} {}", e.point, interval(e, 2))
                } else {
                    format!("{:.2} (1 seed each)", e.point)
                }
            }
            _ => "—".into(),
        };
        let wall = mean(a.seeds.iter().map(|s| s.wall_s).filter(|w| w.is_finite()));
        let sps = mean(a.seeds.iter().filter(|s| s.wall_s > 0.0).map(|s| s.steps as f64 / s.wall_s));
        let seeds: Vec<String> = a.seeds.iter().map(|s| s.seed.to_string()).collect();
        let cells = [
            format!("{}{}", a.label, if a.peer { " (peer)" } else { "" }),
            seeds.join(","),
            at.join(" / "),
            format!("{} ({}..{})", cell(last(a)), cell(range.map(|r| r.0)), cell(range.map(|r| r.1))),
            spread,
            ratio,
            improvement,
            wall.map(|w| format!("{:.1}", w / 60.0)).unwrap_or_else(|| "—".into()),
            cell(sps),
        ];
        crate::report::row(&mut t, &cells);
    }
    t
}

/// `OUT/README.md` and `OUT/curves.svg` from what OUT holds, every run cut at `horizon` steps.
pub fn write_report(out: &Path, title: &str, reference: Option<&str>, horizon: Option<u64>) -> Result<PathBuf> {
    let mut arms = read_arms(out)?;
    if let Some(h) = horizon {
        arms.iter_mut().flat_map(|a| a.seeds.iter_mut()).for_each(|s| s.truncate(h));
    }
    if arms.is_empty() {
        bail!("{}: no finished runs or peer CSVs", out.display());
    }
    let bin = bin_of(&arms);
    let series: Vec<Series> = arms
        .iter()
        .map(|a| Series {
            label: format!("{}{} ({} seeds)", a.label, if a.peer { " (peer)" } else { "" }, a.seeds.len()),
            per_seed: a.seeds.iter().map(|s| s.binned(bin)).collect(),
        })
        .collect();
    let caption = format!("training return per {} k steps; {}", bin / 1000, crate::report::band_note(&series));
    svg(&out.join("curves.svg"), title, "env steps", &[(caption, series)])?;
    let reference_line = match reference {
        Some(r) => format!("Ratio: each arm's mean of the last {LAST_EPISODES} episodes over that of `{r}`. "),
        None => String::new(),
    };
    let cut = match horizon {
        Some(h) => format!("Every run is cut at {} k env steps (no wall-clock then). ", h / 1000),
        None => String::new(),
    };
    let text = format!(
        "# {title}\n\nWritten by `launcher bench-learning` (see BENCHMARKS.md). {cut}Return at N k = mean over seeds of the \
         training episodes ending in the {} k steps up to N k. {reference_line}Wall-clock and env steps/s are as \
         measured in these runs (the machine may have run other jobs beside them).\n\n{}\n![curves](curves.svg)\n",
        bin / 1000,
        table(&arms, reference)
    );
    let path = out.join("README.md");
    common::files::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// Copies a peer's CSVs (`LABEL=FILE[,FILE...]`, one per seed in `seeds` order) into OUT/peers.
pub fn take_peer(out: &Path, spec: &str, seeds: &[u64]) -> Result<()> {
    let (label, files) = spec.split_once('=').with_context(|| format!("--peer {spec}: expected LABEL=CSV[,CSV...]"))?;
    let files: Vec<&str> = files.split(',').collect();
    if files.len() != seeds.len() {
        bail!("--peer {label}: {} files for {} seeds", files.len(), seeds.len());
    }
    let dir = out.join("peers").join(label);
    std::fs::create_dir_all(&dir)?;
    for (file, seed) in files.iter().zip(seeds) {
        // Read once, checked, then written by rename: the copy is the text checked, and a CSV
        // given from OUT/peers itself (the table rewritten with the files it holds) is not
        // truncated by copying it onto itself.
        let text = common::files::read_text(file).with_context(|| format!("{file}: cannot read"))?;
        parse_peer_csv(&text, Path::new(file), *seed)?;
        common::files::write_atomic(&dir.join(format!("seed{seed}.csv")), text.as_bytes())
            .with_context(|| format!("{file}: cannot copy"))?;
    }
    Ok(())
}

/// Runs `config` for every seed not finished under OUT/runs/<label>, `jobs` at a time, each as
/// `launcher run --inline` in its own process, without MCAP logs (`jobs`: an unfinished run
/// starts again).
pub fn run_seeds(config: &Path, label: &str, seeds: &[u64], sets: &[String], jobs: usize, out: &Path) -> Result<()> {
    let root = out.join("runs").join(label);
    let runs: Vec<crate::run::jobs::Job> = seeds
        .iter()
        .map(|seed| {
            let mut all = vec![format!("seed={seed}"), "train.log_mcap=false".to_string()];
            all.extend(sets.iter().cloned());
            crate::run::jobs::Job {
                label: format!("{label} seed {seed}"),
                dir: root.join(format!("seed{seed}")),
                sets: all,
            }
        })
        .collect();
    crate::run::jobs::run(config, &runs, jobs, &format!("bench-learning {label}"))
}

/// `launcher bench-learning`: SAC learning over seeds beside a peer's: runs CONFIG for each seed
/// (inline, --jobs at once) into OUT/runs/LABEL/, takes --peer CSVs into OUT/peers/, writes
/// OUT/README.md and curves.svg.
#[derive(clap::Args)]
pub struct BenchLearningArgs {
    /// An experiment config to run (none: only rewrite the report from what OUT holds).
    config: Option<PathBuf>,
    #[arg(long)]
    out: PathBuf,
    /// The arm's name (default: the config's file name).
    #[arg(long)]
    label: Option<String>,
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    seeds: Vec<u64>,
    /// Env steps per run (sets train.epochs; default: the config's).
    #[arg(long)]
    steps: Option<usize>,
    /// Runs at once (one core each).
    #[arg(long, default_value_t = 2, value_parser = crate::args::count::<1, 4096>)]
    jobs: usize,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// A peer's per-episode CSVs for --seeds, in order: LABEL=FILE,FILE,... (scripts/peers/).
    #[arg(long = "peer", value_name = "LABEL=CSV,...")]
    peers: Vec<String>,
    /// The arm the table's ratio divides by (e.g. the peer's label).
    #[arg(long)]
    reference: Option<String>,
    #[arg(long, default_value = "SAC learning")]
    title: String,
    /// Cut every run at this many env steps in the table and curves.
    #[arg(long)]
    horizon: Option<u64>,
}

impl BenchLearningArgs {
    pub fn run(mut self) -> Result<()> {
        crate::args::distinct("--seeds", &self.seeds)?;
        let mut taken = vec![("seed", "--seeds"), ("train.log_mcap", "bench-learning (its runs log no MCAP)")];
        if self.steps.is_some() {
            taken.push(("train.epochs", "--steps"));
        }
        crate::args::sets_not_taken(&self.sets, &taken)?;
        for p in &self.peers {
            take_peer(&self.out, p, &self.seeds)?;
        }
        if let Some(config) = &self.config {
            if let Some(steps) = self.steps {
                let per_epoch = common::config::Config::load(config, &self.sets)?.train.steps_per_epoch;
                anyhow::ensure!(
                    steps > 0 && steps % per_epoch == 0,
                    "--steps must be a positive multiple of train.steps_per_epoch ({per_epoch})"
                );
                self.sets.push(format!("train.epochs={}", steps / per_epoch));
            }
            let label = self.label.clone().unwrap_or_else(|| {
                config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into())
            });
            run_seeds(config, &label, &self.seeds, &self.sets, self.jobs, &self.out)?;
        }
        let report = write_report(&self.out, &self.title, self.reference.as_deref(), self.horizon)?;
        common::say_out!("{}", report.display());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(seed: u64, rets: &[f64]) -> SeedCurve {
        let episodes = rets.iter().enumerate().map(|(i, r)| ((i as u64 + 1) * 1000, *r)).collect();
        SeedCurve { seed, episodes, steps: rets.len() as u64 * 1000, wall_s: 100.0 }
    }

    #[test]
    fn bins_last_episodes_and_ratio() {
        // 20 episodes of 1000 steps: returns 1..=20 and twice that.
        let a: Vec<f64> = (1..=20).map(f64::from).collect();
        let b: Vec<f64> = a.iter().map(|v| v * 2.0).collect();
        let ours = Arm { label: "ours".into(), peer: false, seeds: vec![curve(0, &a), curve(1, &a)] };
        let peer = Arm { label: "peer".into(), peer: true, seeds: vec![curve(0, &b)] };
        // Episodes ending in (5 k, 10 k]: returns 6..=10.
        assert_eq!(ours.seeds[0].at(10_000, 5000), Some(8.0));
        assert_eq!(ours.seeds[0].last(10), Some(15.5));
        assert_eq!(ours.seeds[0].binned(5000), vec![(5000.0, 3.0), (10000.0, 8.0), (15000.0, 13.0), (20000.0, 18.0)]);
        // 20 k steps: bins of 1 k, marks at 5, 10 and 20 k.
        let t = table(&[peer, ours], Some("peer"));
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0].split('|').nth(3).unwrap().trim(), "return at 5 k / 10 k / 20 k");
        assert_eq!(lines[2], "| peer (peer) | 0 | 10 / 20 / 40 | 31 (31..31) | — | 1.00× | — | 1.7 | 200 |");
        // Two equal seeds: the interval is the point; each of ours is below the peer's one run.
        assert_eq!(
            lines[3],
            "| ours | 0,1 | 5 / 10 / 20 | 16 (16..16) | [16, 16] | 0.50× | 0.00 [0.00, 0.00] | 1.7 | 200 |"
        );
    }

    #[test]
    fn peer_csv_errors_name_the_line() {
        let dir = std::env::temp_dir().join(format!("bench-learning-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.csv");
        std::fs::write(&path, "step,episodic_return,seconds\n1000,-3.5,1.0\n2000,4.0,2.5\n").unwrap();
        let c = read_peer_csv(&path, 7).unwrap();
        assert_eq!((c.seed, c.episodes, c.steps, c.wall_s), (7, vec![(1000, -3.5), (2000, 4.0)], 2000, 2.5));
        std::fs::write(&path, "step,episodic_return,seconds\n1000,x,1.0\n").unwrap();
        let err = read_peer_csv(&path, 0).unwrap_err().to_string();
        assert!(err.ends_with("p.csv: line 2 is not step,episodic_return,seconds"), "{err}");
        for (rows, why) in [
            ("1000,nan,1.0", "line 2: episodic return NaN is not finite"),
            ("1000,1.0,1.0\n2000,inf,2.0", "line 3: episodic return inf is not finite"),
            ("1000,1.0,1.0\n500,2.0,2.0", "line 3: step 500 comes after step 1000"),
        ] {
            std::fs::write(&path, format!("step,episodic_return,seconds\n{rows}\n")).unwrap();
            let err = read_peer_csv(&path, 0).unwrap_err().to_string();
            assert_eq!(err, format!("{}: {why}", path.display()));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--peer` with the CSVs OUT/peers already holds (the table rewritten from OUT) keeps them;
    /// `std::fs::copy` of a file onto itself truncated it to nothing.
    #[test]
    fn a_peer_csv_taken_from_out_itself_is_kept() {
        let out = std::env::temp_dir().join(format!("bench-learning-take-{}", std::process::id()));
        let held = out.join("peers/cleanrl");
        std::fs::create_dir_all(&held).unwrap();
        let text = "step,episodic_return,seconds\n1000,-3.5,1.0\n2000,4.0,2.5\n";
        std::fs::write(held.join("seed0.csv"), text).unwrap();
        let new = out.join("seed1.csv");
        std::fs::write(&new, text.replace("4.0", "5.0")).unwrap();
        let spec = format!("cleanrl={},{}", held.join("seed0.csv").display(), new.display());
        take_peer(&out, &spec, &[0, 1]).unwrap();
        assert_eq!(std::fs::read_to_string(held.join("seed0.csv")).unwrap(), text);
        assert_eq!(std::fs::read_to_string(held.join("seed1.csv")).unwrap(), text.replace("4.0", "5.0"));
        let names: Vec<_> = std::fs::read_dir(&held).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "no temporary file left: {names:?}");
        std::fs::remove_dir_all(&out).unwrap();
    }
}
