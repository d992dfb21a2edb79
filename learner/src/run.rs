//! A run directory and the single-process run loop (`launcher run CONFIG --inline`): the actor
//! loop and the learner in one thread, one update per inserted transition. Same seed and config
//! give bit-identical metrics (all but `time/*`) and checkpoints.
//!
//! Run directory: `config.toml` (the resolved config), `metrics.jsonl` (one object per epoch),
//! `checkpoint.ckpt` (latest), `summary.json` (at the end).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use actor::worker::ActorLoop;
use anyhow::{Context, Result, bail};
use common::checkpoint::write_atomic;
use common::config::{Config, Mode};
use serde_json::{Map, Value, json};

use crate::agent::{Learner, UpdateStats, streams};
use crate::eval::{EvalResult, evaluate};

pub const CONFIG_FILE: &str = "config.toml";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";
pub const SUMMARY_FILE: &str = "summary.json";

/// Creates `dir` (which must not exist or be empty) and writes the resolved config into it.
pub fn prepare_run_dir(dir: &Path, config: &Config) -> Result<()> {
    if dir.exists() && std::fs::read_dir(dir).map(|mut d| d.next().is_some()).unwrap_or(true) {
        bail!("{}: run directory exists and is not empty; pass a new --run-dir", dir.display());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create run directory", dir.display()))?;
    write_atomic(&dir.join(CONFIG_FILE), config.to_toml().as_bytes())
        .with_context(|| format!("{}: cannot write config", dir.display()))
}

/// Means of the update statistics over an epoch.
#[derive(Default)]
struct EpochStats {
    updates: u64,
    sums: [f64; 9],
    episode_returns: Vec<f64>,
}

const STAT_NAMES: [&str; 9] = [
    "losses/qf_loss",
    "losses/vf_loss",
    "losses/policy_loss",
    "charts/entropy",
    "charts/q_mean",
    "charts/v_mean",
    "losses/disc_loss",
    "charts/disc_accuracy",
    "charts/pseudo_reward",
];

impl EpochStats {
    fn add(&mut self, s: &UpdateStats) {
        let d = s.disc.unwrap_or_default();
        let vals = [
            s.sac.q_loss,
            s.sac.v_loss,
            s.sac.policy_loss,
            s.sac.entropy,
            s.sac.q_mean,
            s.sac.v_mean,
            d.loss,
            d.accuracy,
            d.mean_reward,
        ];
        for (sum, v) in self.sums.iter_mut().zip(vals) {
            *sum += v as f64;
        }
        self.updates += 1;
    }

    fn write(&self, m: &mut Map<String, Value>, diayn: bool) {
        let n = if diayn { STAT_NAMES.len() } else { 6 };
        for (name, sum) in STAT_NAMES.iter().zip(self.sums).take(n) {
            let v = if self.updates > 0 { json!(sum / self.updates as f64) } else { Value::Null };
            m.insert((*name).into(), v);
        }
        let ret = if self.episode_returns.is_empty() {
            Value::Null
        } else {
            json!(self.episode_returns.iter().sum::<f64>() / self.episode_returns.len() as f64)
        };
        m.insert("charts/episodic_return".into(), ret);
        m.insert("charts/episodes".into(), json!(self.episode_returns.len()));
    }
}

fn eval_fields(m: &mut Map<String, Value>, r: &EvalResult, diayn: bool) {
    let headline = if diayn { &r.disc_return } else { &r.task_return };
    m.insert("eval/return".into(), json!(EvalResult::mean(headline)));
    m.insert("eval/task_return_per_skill".into(), json!(r.task_return));
    m.insert("eval/env_return_per_skill".into(), json!(r.env_return));
    if diayn {
        m.insert("eval/disc_return_per_skill".into(), json!(r.disc_return));
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    pub transitions_inserted: u64,
    pub updates: u64,
    pub dropped: u64,
    pub actor_restarts: u64,
    pub wall_s: f64,
    pub final_eval_return: Option<f64>,
}

/// Runs the whole config in this thread. `progress` gets each epoch's metrics object.
pub fn run_inline(config: &Config, dir: &Path, progress: &mut dyn FnMut(&Map<String, Value>)) -> Result<Summary> {
    let diayn = config.mode == Mode::Diayn;
    let mut learner = Learner::new(config);
    let mut actor = ActorLoop::new(config, 0, config.seed ^ (streams::ACTOR << 40))?;
    let skills: Vec<u32> = if diayn { (0..config.num_skills() as u32).collect() } else { vec![0] };
    let metrics_path = dir.join(METRICS_FILE);
    let mut metrics = std::fs::File::create(&metrics_path).with_context(|| format!("{}", metrics_path.display()))?;
    let start = Instant::now();
    let mut final_eval = None;
    let envs = actor.num_envs();
    let steps_per_epoch = config.train.steps_per_epoch.div_ceil(envs);
    let mut fresh = Vec::with_capacity(envs);
    for epoch in 1..=config.train.epochs {
        let epoch_start = Instant::now();
        let mut stats = EpochStats::default();
        let updates_before = learner.counters.updates;
        for _ in 0..steps_per_epoch {
            fresh.clear();
            actor.step(&learner.sac.nets.policy_params, learner.counters.updates, |t| fresh.push(*t))?;
            for t in &fresh {
                learner.insert(t);
                if learner.ready() {
                    let s = learner.update();
                    stats.add(&s);
                }
            }
            stats.episode_returns.extend(actor.take_finished().iter().map(|e| e.task_return));
        }
        learner.counters.epochs = epoch as u64;
        let train_s = epoch_start.elapsed().as_secs_f64();

        let mut m = Map::new();
        m.insert("epoch".into(), json!(epoch));
        m.insert("env_steps".into(), json!(learner.counters.env_steps));
        m.insert("updates".into(), json!(learner.counters.updates));
        stats.write(&mut m, diayn);
        let last = epoch == config.train.epochs;
        if last || epoch % config.train.eval_every == 0 {
            let seed = config.seed ^ (streams::EVAL << 40) ^ epoch as u64;
            let policy = actor.policy().clone();
            let r = evaluate(config, &policy, &learner.sac.nets.policy_params, learner.disc.as_ref(), &skills, seed)?;
            eval_fields(&mut m, &r, diayn);
            final_eval = m.get("eval/return").and_then(Value::as_f64);
        }
        let every = config.train.checkpoint_every;
        if last || (every > 0 && epoch % every == 0) {
            crate::checkpoint::save(&learner, &dir.join(CHECKPOINT_FILE))?;
        }
        let wall = start.elapsed().as_secs_f64();
        m.insert("time/wall_s".into(), json!(wall));
        m.insert("time/sps".into(), json!((steps_per_epoch * envs) as f64 / train_s));
        m.insert("time/ups".into(), json!((learner.counters.updates - updates_before) as f64 / train_s));
        writeln!(metrics, "{}", Value::Object(m.clone()))?;
        metrics.flush()?;
        progress(&m);
    }
    let summary = Summary {
        transitions_inserted: learner.counters.env_steps,
        updates: learner.counters.updates,
        dropped: 0,
        actor_restarts: 0,
        wall_s: start.elapsed().as_secs_f64(),
        final_eval_return: final_eval,
    };
    write_atomic(&dir.join(SUMMARY_FILE), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    Ok(summary)
}

/// `runs/<config name>-<unix seconds>`: a fresh default run directory.
pub fn default_run_dir(config_path: &Path) -> PathBuf {
    let stem = config_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from("runs").join(format!("{stem}-{secs}"))
}
