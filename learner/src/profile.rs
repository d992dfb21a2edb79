//! Reward profiles (thesis Figure 12.2): how each discriminator's reward rises along straight
//! lines in observation space from random initial states to high-reward states. High-reward
//! states are the `high_per_skill` observations of each skill's deterministic rollout of the
//! DIAYN policy that the original discriminator scores highest; each line is rewarded for the
//! goal's skill: clamp(log q(z_goal|x), log_q_min) − log p(z) at `points` evenly spaced x.
//! A flatter, earlier-rising profile is a reward that is easier to climb.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use common::config::Config;
use common::files::write_atomic;
use common::nets::nn::Cache;
use common::sim::env::Env;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::discriminator::Discriminator;
use crate::eval::{EvalSpec, evaluate};

pub const CSV_FILE: &str = "profile.csv";
pub const JSON_FILE: &str = "profile.json";

/// Sizes of the profile (the thesis's values by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProfileSpec {
    random_states: usize,
    high_per_skill: usize,
    pub pairs: usize,
    points: usize,
}

impl Default for ProfileSpec {
    fn default() -> Self {
        ProfileSpec { random_states: 1000, high_per_skill: 5, pairs: 1000, points: 100 }
    }
}

/// Everything a profile is computed from.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileInput {
    /// The DIAYN run's config (env, policy shape, skills, log q clamp, seed).
    pub config: Config,
    /// Checkpoint whose policy finds the high-reward states.
    pub policy: PathBuf,
    /// (name, checkpoint) per discriminator; the first is the original and picks the goals.
    pub discriminators: Vec<(String, PathBuf)>,
    pub spec: ProfileSpec,
}

impl ProfileInput {
    /// The inputs as `DIR/profile.json` records them: the config as `run_dir::comparable` has it
    /// (the learner thread count is no input: a profile does not depend on it), the checkpoints
    /// relative to `dir` (a pipeline directory copied elsewhere names its own stages).
    fn describe(&self, dir: &Path) -> serde_json::Value {
        let here = |p: &Path| common::paths::relative_to(p, dir);
        json!({
            "config": crate::run_dir::comparable(&self.config).to_toml(),
            "policy": here(&self.policy),
            "discriminators": self.discriminators.iter().map(|(n, p)| (n, here(p))).collect::<Vec<_>>(),
            "spec": self.spec,
        })
    }

    /// The policy's checkpoint, then each discriminator's.
    fn checkpoints(&self) -> impl Iterator<Item = &PathBuf> {
        std::iter::once(&self.policy).chain(self.discriminators.iter().map(|(_, p)| p))
    }

    /// Each checkpoint as one file wherever it was named from (`paths::absolute`).
    fn files(&self) -> Vec<PathBuf> {
        self.checkpoints().map(|p| common::paths::absolute(p)).collect()
    }

    /// Each checkpoint named by its last three components (`seed<N>/<stage>/<file>`): how a
    /// profile recorded with absolute paths is known in a pipeline directory copied elsewhere.
    fn in_place(&self) -> Vec<PathBuf> {
        let tail = |p: &Path| -> PathBuf {
            let parts: Vec<_> = p.components().collect();
            parts[parts.len().saturating_sub(3)..].iter().collect()
        };
        self.checkpoints().map(|p| tail(p)).collect()
    }

    fn names(&self) -> Vec<&str> {
        self.discriminators.iter().map(|(n, _)| n.as_str()).collect()
    }
}

/// Mean and std of each discriminator's reward at each point, over all lines.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub names: Vec<String>,
    /// Percent of the start-to-goal distance still to go at each point (100 … 0).
    pub distance: Vec<f64>,
    /// [disc][point]
    pub mean: Vec<Vec<f64>>,
    pub std: Vec<Vec<f64>>,
}

/// `points` evenly spaced observations from `start` to `goal` (both included), appended to `out`
/// column-major (one observation after the other).
pub fn line_points(start: &[f32], goal: &[f32], points: usize, out: &mut Vec<f32>) {
    for k in 0..points {
        let t = if points > 1 { k as f32 / (points - 1) as f32 } else { 1.0 };
        out.extend(start.iter().zip(goal).map(|(s, g)| s + (g - s) * t));
    }
}

/// Percent of the distance to the goal left at point k of `points`.
pub fn distance_left(k: usize, points: usize) -> f64 {
    if points > 1 { 100.0 * (1.0 - k as f64 / (points - 1) as f64) } else { 0.0 }
}

/// Indices of the `n` largest values (ties to the earlier index), largest first.
fn top_n(values: &[f32], n: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..values.len()).collect();
    idx.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    idx.truncate(n);
    idx
}

pub fn compute(input: &ProfileInput) -> Result<Profile> {
    let (config, spec) = (&input.config, &input.spec);
    anyhow::ensure!(
        spec.random_states > 0 && spec.high_per_skill > 0 && spec.pairs > 0 && spec.points > 1,
        "profile: random_states, high_per_skill and pairs must be positive and points at least 2"
    );
    // Each file read once (the DIAYN checkpoint is both the policy and a discriminator).
    let mut files = std::collections::BTreeMap::new();
    for path in input.discriminators.iter().map(|(_, p)| p).chain([&input.policy]) {
        if !files.contains_key(path) {
            files.insert(path.clone(), common::checkpoint::Checkpoint::read(path)?);
        }
    }
    let discs: Vec<Discriminator> = input
        .discriminators
        .iter()
        .map(|(_, path)| crate::stored::checked_discriminator(&files[path], path, config))
        .collect::<Result<_>>()?;
    let agent = crate::stored::agent_of(&files[&input.policy], &input.policy, config)?;
    let o = common::sim::env::obs_dim(&config.env);
    let seed = common::seeds::profile(config.seed);
    let mut starts = Vec::with_capacity(spec.random_states * o);
    let mut obs = vec![0.0f64; o];
    let mut env = Env::new(&config.env)?;
    for i in 0..spec.random_states {
        env.seed(seed.wrapping_add(i as u64));
        env.reset(&mut obs);
        starts.extend(obs.iter().map(|&v| v as f32));
    }
    // High-reward states: each skill's best-scored observations on the original discriminator.
    let skills: Vec<u32> = (0..config.num_skills() as u32).collect();
    let critic = Some(common::nets::policy::Critic { net: &agent.q, params: &agent.q_params });
    let rollouts = EvalSpec { skills: &skills, tasks: &[], discs: &[], episodes: 1, record: true, critic };
    let visited = evaluate(config, &agent.policy, &agent.policy_params, &rollouts, seed)?.visited;
    let (log_q_min, s) = (config.retrain.log_q_min(), config.num_skills());
    let (mut cache, mut log_q) = (Cache::default(), Vec::new());
    let mut goals: Vec<(u32, Vec<f32>)> = Vec::new();
    for (&z, states) in skills.iter().zip(&visited) {
        discs[0].log_probabilities(states, &mut cache, &mut log_q);
        let scores: Vec<f32> = log_q.chunks_exact(s).map(|p| p[z as usize].max(log_q_min)).collect();
        for i in top_n(&scores, spec.high_per_skill) {
            goals.push((z, states[i * o..][..o].to_vec()));
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut sum, mut sum_sq) =
        (vec![vec![0.0f64; spec.points]; discs.len()], vec![vec![0.0f64; spec.points]; discs.len()]);
    let mut line = Vec::with_capacity(spec.points * o);
    for _ in 0..spec.pairs {
        let start = &starts[rng.random_range(0..spec.random_states) * o..][..o];
        let (z, goal) = &goals[rng.random_range(0..goals.len())];
        line.clear();
        line_points(start, goal, spec.points, &mut line);
        for (k, d) in discs.iter().enumerate() {
            d.log_probabilities(&line, &mut cache, &mut log_q);
            for (j, p) in log_q.chunks_exact(s).enumerate() {
                let r = (p[*z as usize].max(log_q_min) - d.log_p_z()) as f64;
                sum[k][j] += r;
                sum_sq[k][j] += r * r;
            }
        }
    }
    let n = spec.pairs as f64;
    let mean: Vec<Vec<f64>> = sum.iter().map(|row| row.iter().map(|v| v / n).collect()).collect();
    let std = sum_sq
        .iter()
        .zip(&mean)
        .map(|(sq, m)| sq.iter().zip(m).map(|(q, m)| (q / n - m * m).max(0.0).sqrt()).collect())
        .collect();
    Ok(Profile {
        names: input.discriminators.iter().map(|(n, _)| n.clone()).collect(),
        distance: (0..spec.points).map(|k| distance_left(k, spec.points)).collect(),
        mean,
        std,
    })
}

impl Profile {
    pub fn to_csv(&self) -> String {
        let mut out = String::from("discriminator,point,distance_left_pct,mean,std\n");
        for (k, name) in self.names.iter().enumerate() {
            for (j, d) in self.distance.iter().enumerate() {
                out.push_str(&format!("{name},{j},{d},{},{}\n", self.mean[k][j], self.std[k][j]));
            }
        }
        out
    }

    /// Reads back what `to_csv` wrote.
    pub fn from_csv(text: &str, path: &Path) -> Result<Profile> {
        let mut p = Profile { names: Vec::new(), distance: Vec::new(), mean: Vec::new(), std: Vec::new() };
        for (i, line) in text.lines().enumerate().skip(1) {
            let bad = || format!("{}: line {}: expected discriminator,point,distance,mean,std", path.display(), i + 1);
            let f: Vec<&str> = line.split(',').collect();
            anyhow::ensure!(f.len() == 5, bad());
            let num = |s: &str| s.parse::<f64>().with_context(bad);
            if p.names.last().map(String::as_str) != Some(f[0]) {
                p.names.push(f[0].to_string());
                p.mean.push(Vec::new());
                p.std.push(Vec::new());
            }
            if p.names.len() == 1 {
                p.distance.push(num(f[2])?);
            }
            p.mean.last_mut().expect("pushed").push(num(f[3])?);
            p.std.last_mut().expect("pushed").push(num(f[4])?);
        }
        Ok(p)
    }
}

/// Whether `dir` holds the profile of exactly `input`.
pub fn finished(dir: &Path, input: &ProfileInput) -> Result<bool> {
    let Ok(text) = common::files::read_text(dir.join(JSON_FILE)) else { return Ok(false) };
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
    let Some(mut stored) = doc.get("input").cloned() else { return Ok(false) };
    // A profile recorded before `describe` took the comparable config kept its thread count.
    if let Some(config) = stored["config"].as_str().and_then(|t| Config::parse(t, "profile.json", &[]).ok()) {
        stored["config"] = json!(crate::run_dir::comparable(&config).to_toml());
    }
    let recorded = ProfileInput {
        policy: common::paths::resolve_from(
            &serde_json::from_value::<PathBuf>(stored["policy"].clone()).unwrap_or_default(),
            dir,
        ),
        discriminators: serde_json::from_value::<Vec<(String, PathBuf)>>(stored["discriminators"].clone())
            .unwrap_or_default()
            .into_iter()
            .map(|(n, p)| (n, common::paths::resolve_from(&p, dir)))
            .collect(),
        ..input.clone()
    };
    let want = input.describe(dir);
    let same_settings = stored["config"] == want["config"] && stored["spec"] == want["spec"];
    let same_files = recorded.names() == input.names()
        && (recorded.files() == input.files() || recorded.in_place() == input.in_place());
    let same = same_settings && same_files;
    Ok(same && dir.join(CSV_FILE).exists())
}

/// Computes the profile and writes `DIR/profile.csv` and `DIR/profile.json` (inputs, wall time).
pub fn run(input: &ProfileInput, dir: &Path) -> Result<()> {
    let start = std::time::Instant::now();
    let profile = compute(input)?;
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    write_atomic(&dir.join(CSV_FILE), profile.to_csv().as_bytes())?;
    let doc = json!({ "input": input.describe(dir), "wall_s": start.elapsed().as_secs_f64() });
    write_atomic(&dir.join(JSON_FILE), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_run_evenly_from_start_to_goal() {
        let mut out = Vec::new();
        line_points(&[0.0, 10.0], &[3.0, 4.0], 4, &mut out);
        assert_eq!(out, [0.0, 10.0, 1.0, 8.0, 2.0, 6.0, 3.0, 4.0]);
        let d: Vec<f64> = (0..5).map(|k| distance_left(k, 5)).collect();
        assert_eq!(d, [100.0, 75.0, 50.0, 25.0, 0.0]);
    }

    #[test]
    fn high_states_are_the_top_scores_ties_first_come() {
        assert_eq!(top_n(&[1.0, 5.0, 3.0, 5.0, -8.0], 3), [1, 3, 2]);
        assert_eq!(top_n(&[2.0], 5), [0]);
    }

    #[test]
    fn csv_round_trips() {
        let p = Profile {
            names: vec!["original".into(), "w20".into()],
            distance: vec![100.0, 0.0],
            mean: vec![vec![-1.5, 2.0], vec![0.25, 3.0]],
            std: vec![vec![0.5, 0.0], vec![1.0, 0.125]],
        };
        assert_eq!(Profile::from_csv(&p.to_csv(), Path::new("p.csv")).unwrap(), p);
    }

    /// A profile is the same with another learner thread count (its inputs do not include it,
    /// also as profiles recorded before it kept the count), and not with another setting.
    #[test]
    fn a_finished_profile_is_reused_at_another_thread_count_only() {
        let dir = std::env::temp_dir().join(format!("learner-profile-finished-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let input = |overrides: &[&str]| {
            let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
            let text = "mode = \"diayn\"\n[env]\nkind = \"ant\"\n";
            ProfileInput {
                config: Config::parse(text, "t", &overrides).unwrap(),
                policy: dir.join("seed0/diayn/checkpoint.ckpt"),
                discriminators: vec![("original".into(), dir.join("seed0/diayn/checkpoint.ckpt"))],
                spec: ProfileSpec::default(),
            }
        };
        let record = |described: serde_json::Value| {
            let doc = json!({ "input": described, "wall_s": 1.0 });
            std::fs::write(dir.join(JSON_FILE), doc.to_string()).unwrap();
        };
        let (one, two) = (input(&["train.threads=1"]), input(&["train.threads=2"]));
        record(one.describe(&dir));
        assert!(!finished(&dir, &two).unwrap(), "no profile.csv yet");
        std::fs::write(dir.join(CSV_FILE), "").unwrap();
        assert!(finished(&dir, &two).unwrap());
        assert!(!finished(&dir, &input(&["train.threads=2", "sac.alpha=0.5"])).unwrap());
        // As a profile written before: the config's own TOML, thread count and all.
        let mut old = two.describe(&dir);
        old["config"] = json!(two.config.to_toml());
        assert!(old["config"].as_str().unwrap().contains("threads = 2"));
        record(old);
        assert!(finished(&dir, &one).unwrap());
        // The checkpoints are recorded relative to the profile's directory; the profile copied
        // into another pipeline directory is the same there, and so is one recorded with the
        // absolute paths of the directory it came from.
        record(one.describe(&dir));
        let text = std::fs::read_to_string(dir.join(JSON_FILE)).unwrap();
        assert!(text.contains("\"policy\":\"seed0/diayn/checkpoint.ckpt\""), "{text}");
        let copy = dir.join("copy");
        std::fs::create_dir_all(&copy).unwrap();
        let moved = ProfileInput {
            policy: copy.join("seed0/diayn/checkpoint.ckpt"),
            discriminators: vec![("original".into(), copy.join("seed0/diayn/checkpoint.ckpt"))],
            ..one.clone()
        };
        for recorded in [text.clone(), text.replace("\"seed0/", &format!("\"{}/seed0/", dir.display()))] {
            std::fs::write(copy.join(JSON_FILE), recorded).unwrap();
            std::fs::write(copy.join(CSV_FILE), "").unwrap();
            assert!(finished(&copy, &moved).unwrap());
        }
        let renamed = ProfileInput { discriminators: vec![("w20".into(), moved.policy.clone())], ..moved.clone() };
        assert!(!finished(&copy, &renamed).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
