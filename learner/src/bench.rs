//! `launcher bench-learner`: full DIAYN updates per second with the thesis's shapes
//! (half_cheetah obs 17 + 50 skills, action 6, 2×300 everywhere, K = 4, batch 128).

use std::time::Instant;

use common::config::Config;
use common::ipc::wire::Transition;
use rand::RngExt;

use crate::agent::{Learner, stream_rng};

pub struct BenchResult {
    pub updates: u64,
    seconds: f64,
}

impl BenchResult {
    pub fn updates_per_s(&self) -> f64 {
        self.updates as f64 / self.seconds
    }
}

pub fn diayn_config(threads: usize, q_nets: usize) -> Config {
    let mut config = Config::parse("mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n", "bench", &[]).unwrap();
    config.train.threads = threads;
    config.sac.q_nets = q_nets;
    config
}

/// Times updates for `seconds` after 30 warm-up updates, on a buffer of random transitions.
pub fn bench_updates(config: &Config, seconds: f64) -> BenchResult {
    let mut learner = Learner::new(config).expect("bench config needs no files");
    fill_random(&mut learner, config);
    time_updates(&mut learner, seconds)
}

/// A learner restored from a run's checkpoint (networks and Adam as the run left them), its
/// replay rebuilt from the run's MCAP log when `real_data` and the log is there (else random
/// transitions); the update's cost at a real run's state.
pub fn bench_checkpoint(
    path: &std::path::Path,
    threads: usize,
    real_data: bool,
    seconds: f64,
) -> anyhow::Result<(BenchResult, &'static str)> {
    let c = common::checkpoint::Checkpoint::read(path)?;
    let mut config = crate::stored::header(&c, path)?.config;
    config.train.threads = threads;
    let mut learner = crate::checkpoint::restore(&c, path, &config)?;
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    let mut data = "random";
    if real_data && !common::logs::mcap_log::log_files(dir).is_empty() {
        let steps = learner.counters.env_steps;
        crate::run::rebuild_replay(dir, &mut learner.replay, steps, crate::run::LogFingerprint::new(&config))?;
        data = "the run's own";
    }
    if learner.replay.len() < config.sac.batch_size {
        fill_random(&mut learner, &config);
        data = "random";
    }
    Ok((time_updates(&mut learner, seconds), data))
}

fn time_updates(learner: &mut Learner, seconds: f64) -> BenchResult {
    for _ in 0..30 {
        learner.update();
    }
    let start = Instant::now();
    let mut updates = 0;
    while start.elapsed().as_secs_f64() < seconds {
        learner.update();
        updates += 1;
    }
    BenchResult { updates, seconds: start.elapsed().as_secs_f64() }
}

fn fill_random(learner: &mut Learner, config: &Config) {
    let mut rng = stream_rng(0, 99);
    let skills = config.num_skills().max(1) as u32;
    for _ in 0..config.sac.min_replay {
        let mut t = Transition { skill: rng.random_range(0..skills), ..Default::default() };
        for v in t.obs.iter_mut().chain(t.next_obs.iter_mut()) {
            *v = rng.random_range(-1.0..1.0);
        }
        for v in &mut t.action {
            *v = rng.random_range(-1.0..1.0);
        }
        learner.insert(&t);
    }
}
