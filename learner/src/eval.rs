//! Validation: deterministic rollouts per skill (the component mean the agent's critic values
//! most, `PolicyShape::act_greedy`), all skills stepped together with batched inference. Every episode is scored on each of the given
//! tasks, on the env's own reward and on each given discriminator's pseudo-reward
//! log q(z|s_t) − log p(z).

use common::config::Config;
use common::env::{Env, EnvError};
use common::nn::Cache;
use common::policy::{Critic, GreedyScratch, PolicyShape};
use common::tasks::Task;

use crate::diayn::{Discriminator, argmax};

/// What to roll out and score.
pub struct EvalSpec<'a> {
    pub skills: &'a [u32],
    pub tasks: &'a [Task],
    pub discs: &'a [&'a Discriminator],
    /// Episodes per skill.
    pub episodes: usize,
    /// Keep every observation the rollouts visit (`EvalResult::visited`).
    pub record: bool,
    /// The agent's Q networks, which choose among the component means (none: the heaviest).
    pub critic: Option<Critic<'a>>,
}

/// Mean returns per skill (in `skills` order) over the validation episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalResult {
    /// [task][skill]
    pub task_return: Vec<Vec<f64>>,
    pub env_return: Vec<f64>,
    /// [disc][skill]
    pub disc_return: Vec<Vec<f64>>,
    /// Per disc: fraction of steps where q(z|s) ranks the true skill first.
    pub disc_accuracy: Vec<f64>,
    /// Per disc: fraction of steps where its most likely skill is the first disc's.
    pub disc_agreement: Vec<f64>,
    /// With `EvalSpec::record`: per rollout (skill-major, `episodes` per skill), the observations
    /// it acted on, concatenated.
    pub visited: Vec<Vec<f32>>,
}

impl EvalResult {
    pub fn mean(v: &[f64]) -> f64 {
        if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
    }
}

/// Runs `spec.episodes` episodes for each skill, `eval_max_steps` long at most.
pub fn evaluate(
    config: &Config,
    policy: &PolicyShape,
    params: &[f32],
    spec: &EvalSpec,
    seed: u64,
) -> Result<EvalResult, EnvError> {
    let episodes = spec.episodes.max(1);
    let n = spec.skills.len() * episodes;
    let (o, a, nd) = (policy.obs_dim(), policy.act_dim(), spec.discs.len());
    let mut envs = Vec::with_capacity(n);
    let mut obs = vec![0.0f64; n * o];
    for i in 0..n {
        let mut env = Env::new(&config.env)?;
        env.seed(seed.wrapping_mul(7919).wrapping_add(i as u64));
        env.reset(&mut obs[i * o..][..o]);
        envs.push(env);
    }
    let skill_of: Vec<u16> = (0..n).map(|i| spec.skills[i / episodes] as u16).collect();
    let mut alive = vec![true; n];
    let (mut task_ret, mut env_ret) = (vec![vec![0.0; n]; spec.tasks.len()], vec![0.0; n]);
    let mut disc_ret = vec![vec![0.0; n]; nd];
    let (mut obs32, mut actions, mut act64) = (Vec::new(), vec![0.0f32; n * a], vec![0.0f64; a]);
    let (mut cache, mut disc_cache, mut log_q) = (Cache::default(), Cache::default(), vec![Vec::new(); nd]);
    let (mut scored, mut correct, mut agree) = (0u64, vec![0u64; nd], vec![0u64; nd]);
    let mut scratch = GreedyScratch::default();
    let mut visited = vec![Vec::new(); if spec.record { n } else { 0 }];
    for _ in 0..config.train.eval_max_steps {
        if !alive.iter().any(|&x| x) {
            break;
        }
        obs32.clear();
        obs32.extend(obs.iter().map(|&v| v as f32));
        policy.act_greedy(params, &obs32, &skill_of, spec.critic, &mut cache, &mut scratch, &mut actions);
        for (d, p) in spec.discs.iter().zip(&mut log_q) {
            d.log_probabilities(&obs32, &mut disc_cache, p);
        }
        for i in 0..n {
            if !alive[i] {
                continue;
            }
            if spec.record {
                visited[i].extend_from_slice(&obs32[i * o..][..o]);
            }
            for (d, s) in act64.iter_mut().zip(&actions[i * a..][..a]) {
                *d = *s as f64;
            }
            let step = envs[i].step(&act64, &mut obs[i * o..][..o])?;
            for (ret, task) in task_ret.iter_mut().zip(spec.tasks) {
                ret[i] += task.step_reward(&envs[i], step.reward, &act64);
            }
            env_ret[i] += step.reward;
            if nd > 0 {
                scored += 1;
                let z = skill_of[i] as usize;
                let s = spec.discs[0].num_skills();
                let first_best = argmax(&log_q[0][i * s..][..s]);
                for (k, (d, p)) in spec.discs.iter().zip(&log_q).enumerate() {
                    let p = &p[i * s..][..s];
                    let best = argmax(p);
                    disc_ret[k][i] += (p[z] - d.log_p_z()) as f64;
                    correct[k] += (best == z) as u64;
                    agree[k] += (best == first_best) as u64;
                }
            }
            alive[i] = !(step.terminated || step.truncated);
        }
    }
    let per_skill = |v: &[f64]| v.chunks(episodes).map(|c| c.iter().sum::<f64>() / episodes as f64).collect();
    let frac = |c: &[u64]| c.iter().map(|&c| c as f64 / scored.max(1) as f64).collect();
    Ok(EvalResult {
        task_return: task_ret.iter().map(|v| per_skill(v)).collect(),
        env_return: per_skill(&env_ret),
        disc_return: disc_ret.iter().map(|v| per_skill(v)).collect(),
        disc_accuracy: frac(&correct),
        disc_agreement: frac(&agree),
        visited,
    })
}

