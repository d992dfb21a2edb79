//! Validation: deterministic rollouts (the tanh of the heaviest component's mean) per skill, all
//! skills stepped together with batched inference. Scores each episode on the task reward, the
//! env's own reward and, given a discriminator, its pseudo-reward log q(z|s_t) − log p(z).

use common::config::Config;
use common::env::{Env, EnvError};
use common::nn::Cache;
use common::policy::PolicyShape;
use common::tasks::Task;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::diayn::Discriminator;

/// Mean returns per skill over the validation episodes (one entry in mode `sac`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalResult {
    pub task_return: Vec<f64>,
    pub env_return: Vec<f64>,
    /// Empty without a discriminator.
    pub disc_return: Vec<f64>,
    /// Fraction of validation steps where q(z|s) ranks the true skill first; NaN without one.
    pub disc_accuracy: f64,
}

impl EvalResult {
    pub fn mean(v: &[f64]) -> f64 {
        if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
    }
}

/// Runs `config.train.eval_episodes` episodes for each of `skills`, `eval_max_steps` long at most.
pub fn evaluate(
    config: &Config,
    policy: &PolicyShape,
    params: &[f32],
    disc: Option<&Discriminator>,
    skills: &[u32],
    seed: u64,
) -> Result<EvalResult, EnvError> {
    let episodes = config.train.eval_episodes.max(1);
    let task = Task::from_name(&config.task, config.env.kind).expect("validated config");
    let n = skills.len() * episodes;
    let (o, a) = (policy.obs_dim(), policy.act_dim());
    let mut envs = Vec::with_capacity(n);
    let mut obs = vec![0.0f64; n * o];
    for i in 0..n {
        let mut env = Env::new(&config.env)?;
        env.seed(seed.wrapping_mul(7919).wrapping_add(i as u64));
        env.reset(&mut obs[i * o..][..o]);
        envs.push(env);
    }
    let skill_of: Vec<u16> = (0..n).map(|i| skills[i / episodes] as u16).collect();
    let mut alive = vec![true; n];
    let (mut task_ret, mut env_ret, mut disc_ret) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut obs32, mut actions, mut act64) = (Vec::new(), vec![0.0f32; n * a], vec![0.0f64; a]);
    let (mut cache, mut disc_cache, mut rewards, mut hits) =
        (Cache::default(), Cache::default(), Vec::new(), Vec::new());
    let (mut scored, mut correct) = (0u64, 0u64);
    let mut unused_rng = ChaCha8Rng::seed_from_u64(0);
    for _ in 0..config.train.eval_max_steps {
        if !alive.iter().any(|&x| x) {
            break;
        }
        obs32.clear();
        obs32.extend(obs.iter().map(|&v| v as f32));
        policy.act(params, &obs32, &skill_of, true, &mut unused_rng, &mut cache, &mut actions);
        if let Some(d) = disc {
            d.rewards(&obs32, &skill_of, &mut disc_cache, &mut rewards, &mut hits);
        }
        for i in 0..n {
            if !alive[i] {
                continue;
            }
            for (d, s) in act64.iter_mut().zip(&actions[i * a..][..a]) {
                *d = *s as f64;
            }
            let step = envs[i].step(&act64, &mut obs[i * o..][..o])?;
            let env = &envs[i];
            task_ret[i] += match task {
                Task::Env => step.reward,
                Task::Herf(h) => h.reward(env.qpos_before(), env.qpos(), &act64, env.dt()),
            };
            env_ret[i] += step.reward;
            if disc.is_some() {
                disc_ret[i] += rewards[i] as f64;
                scored += 1;
                correct += hits[i] as u64;
            }
            alive[i] = !(step.terminated || step.truncated);
        }
    }
    let per_skill = |v: &[f64]| v.chunks(episodes).map(|c| c.iter().sum::<f64>() / episodes as f64).collect();
    Ok(EvalResult {
        task_return: per_skill(&task_ret),
        env_return: per_skill(&env_ret),
        disc_return: if disc.is_some() { per_skill(&disc_ret) } else { Vec::new() },
        disc_accuracy: if scored > 0 { correct as f64 / scored as f64 } else { f64::NAN },
    })
}
