//! Runs whole episodes on one environment and reports returns and throughput.

use std::time::Instant;

use common::sim::env::{Env, EnvError};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniform actions in [-1, 1]^n, the actuators' range for both envs.
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    pub fn new(seed: u64) -> Self {
        RandomPolicy { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl RandomPolicy {
    fn act(&mut self, _obs: &[f64], action: &mut [f64]) {
        for a in action {
            *a = self.rng.random_range(-1.0..=1.0);
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    pub steps: u32,
    pub ret: f64,
    pub terminated: bool,
}

#[derive(Clone, Debug)]
pub struct RolloutStats {
    pub episodes: Vec<Episode>,
    pub env_steps: u64,
    pub wall_s: f64,
}

impl RolloutStats {
    pub fn steps_per_s(&self) -> f64 {
        self.env_steps as f64 / self.wall_s
    }
}

/// Runs `episodes` episodes, each until termination or the time limit.
pub fn run_episodes(env: &mut Env, policy: &mut RandomPolicy, episodes: usize) -> Result<RolloutStats, EnvError> {
    let mut obs = vec![0.0; env.obs_dim()];
    let mut action = vec![0.0; env.act_dim()];
    let mut stats = RolloutStats { episodes: Vec::with_capacity(episodes), env_steps: 0, wall_s: 0.0 };
    let start = Instant::now();
    for _ in 0..episodes {
        env.reset(&mut obs);
        let mut episode = Episode { steps: 0, ret: 0.0, terminated: false };
        loop {
            policy.act(&obs, &mut action);
            let step = env.step(&action, &mut obs)?;
            episode.steps += 1;
            episode.ret += step.reward;
            if step.terminated || step.truncated {
                episode.terminated = step.terminated;
                break;
            }
        }
        stats.env_steps += u64::from(episode.steps);
        stats.episodes.push(episode);
    }
    stats.wall_s = start.elapsed().as_secs_f64();
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::sim::env::{EnvKind, EnvSpec, MAX_EPISODE_STEPS};

    #[test]
    fn episodes_run_to_the_time_limit_and_repeat_with_the_seed() {
        let run = || {
            let mut env = Env::new(&EnvSpec::new(EnvKind::HalfCheetah)).unwrap();
            env.seed(3);
            run_episodes(&mut env, &mut RandomPolicy::new(3), 2).unwrap()
        };
        let (a, b) = (run(), run());
        assert_eq!(a.env_steps, 2 * u64::from(MAX_EPISODE_STEPS));
        assert!(a.episodes.iter().all(|e| e.steps == MAX_EPISODE_STEPS && !e.terminated));
        assert_eq!(a.episodes, b.episodes);
        assert_ne!(a.episodes[0].ret, a.episodes[1].ret);
    }
}
