//! Validation: deterministic rollouts per skill (the component mean the agent's critic values
//! most, `PolicyShape::act_greedy`), all skills stepped together with batched inference. Every
//! episode is scored on each of the given tasks, on the env's own reward and on each given
//! discriminator's pseudo-reward as the thesis's code validates it (CLAD-pytorch
//! `algos/diayn_retrain.py`, `validation_epoch_end`): max(log q(z|s_{t+1}), `retrain.log_q_min`)
//! − log p(z), on the observation each action leads to; and, as a second score, unclamped on the
//! state acted in, log q(z|s_t) − log p(z) (what DIAYN's reward uses during training).

use common::config::Config;
use common::nets::nn::Cache;
use common::nets::policy::{Critic, GreedyScratch, PolicyShape};
use common::sim::env::{Env, EnvError};
use common::sim::tasks::Task;

use crate::discriminator::{Discriminator, argmax};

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
    pub(crate) task_return: Vec<Vec<f64>>,
    pub env_return: Vec<f64>,
    /// [disc][skill]: clamped, on the next observation.
    pub disc_return: Vec<Vec<f64>>,
    /// [disc][skill]: unclamped, on the observation acted in.
    pub disc_return_unclamped: Vec<Vec<f64>>,
    /// Per disc: fraction of steps where q(z|s) ranks the true skill first.
    pub disc_accuracy: Vec<f64>,
    /// Per disc: fraction of steps where its most likely skill is the first disc's.
    pub(crate) disc_agreement: Vec<f64>,
    /// Steps an episode lived (up to `eval_max_steps`; fewer where it terminated), per skill.
    pub steps: Vec<f64>,
    /// With `EvalSpec::record`: per rollout (skill-major, `episodes` per skill), the observations
    /// it acted on, concatenated.
    pub(crate) visited: Vec<Vec<f32>>,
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
    evaluate_watched(config, policy, params, spec, seed, &mut |_, _| {})
}

/// `evaluate`, handing each rollout's env to `watch` (rollout index, skill-major) after its reset
/// and after each of its steps: what `launcher render` draws.
pub fn evaluate_watched(
    config: &Config,
    policy: &PolicyShape,
    params: &[f32],
    spec: &EvalSpec,
    seed: u64,
    watch: &mut dyn FnMut(usize, &mut Env),
) -> Result<EvalResult, EnvError> {
    let episodes = spec.episodes.max(1);
    let n = spec.skills.len() * episodes;
    let (o, a, nd) = (policy.obs_dim(), policy.act_dim(), spec.discs.len());
    let mut envs = Vec::with_capacity(n);
    let mut obs = vec![0.0f64; n * o];
    for i in 0..n {
        let mut env = Env::new(&config.env)?;
        env.seed(common::seeds::eval_env(seed, i));
        env.reset(&mut obs[i * o..][..o]);
        watch(i, &mut env);
        envs.push(env);
    }
    let skill_of: Vec<u16> = (0..n).map(|i| spec.skills[i / episodes] as u16).collect();
    let mut alive = vec![true; n];
    let (mut task_ret, mut env_ret) = (vec![vec![0.0; n]; spec.tasks.len()], vec![0.0; n]);
    let (mut disc_ret, mut disc_raw) = (vec![vec![0.0; n]; nd], vec![vec![0.0; n]; nd]);
    let mut stepped = vec![false; n];
    let mut lived = vec![0.0f64; n];
    let log_q_min = config.retrain.log_q_min();
    let (mut obs32, mut actions, mut act64) = (Vec::new(), vec![0.0f32; n * a], vec![0.0f64; a]);
    let (mut cache, mut disc_cache, mut log_q) = (Cache::default(), Cache::default(), vec![Vec::new(); nd]);
    let (mut scored, mut correct, mut agree) = (0u64, vec![0u64; nd], vec![0u64; nd]);
    let mut scratch = GreedyScratch::default();
    let mut sampler = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    let critic = spec.critic.filter(|_| config.train.eval_action == common::config::EvalAction::ArgmaxQ);
    let mut visited = vec![Vec::new(); if spec.record { n } else { 0 }];
    for _ in 0..config.train.eval_max_steps {
        if !alive.iter().any(|&x| x) {
            break;
        }
        obs32.clear();
        obs32.extend(obs.iter().map(|&v| v as f32));
        if config.train.eval_action == common::config::EvalAction::Sample {
            policy.act(params, &obs32, &skill_of, false, &mut sampler, &mut cache, &mut actions);
        } else {
            policy.act_greedy(params, &obs32, &skill_of, critic, &mut cache, &mut scratch, &mut actions);
        }
        for (d, p) in spec.discs.iter().zip(&mut log_q) {
            d.log_probabilities(&obs32, &mut disc_cache, p);
        }
        for i in 0..n {
            stepped[i] = alive[i];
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
            lived[i] += 1.0;
            watch(i, &mut envs[i]);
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
                    disc_raw[k][i] += (p[z] - d.log_p_z()) as f64;
                    correct[k] += (best == z) as u64;
                    agree[k] += (best == first_best) as u64;
                }
            }
            alive[i] = !(step.terminated || step.truncated);
        }
        if nd > 0 {
            obs32.clear();
            obs32.extend(obs.iter().map(|&v| v as f32));
            let s = spec.discs[0].num_skills();
            for (k, (d, p)) in spec.discs.iter().zip(&mut log_q).enumerate() {
                d.log_probabilities(&obs32, &mut disc_cache, p);
                for i in (0..n).filter(|&i| stepped[i]) {
                    let z = skill_of[i] as usize;
                    disc_ret[k][i] += (p[i * s + z].max(log_q_min) - d.log_p_z()) as f64;
                }
            }
        }
    }
    let per_skill = |v: &[f64]| v.chunks(episodes).map(|c| c.iter().sum::<f64>() / episodes as f64).collect();
    let frac = |c: &[u64]| c.iter().map(|&c| c as f64 / scored.max(1) as f64).collect();
    Ok(EvalResult {
        task_return: task_ret.iter().map(|v| per_skill(v)).collect(),
        env_return: per_skill(&env_ret),
        disc_return: disc_ret.iter().map(|v| per_skill(v)).collect(),
        disc_return_unclamped: disc_raw.iter().map(|v| per_skill(v)).collect(),
        disc_accuracy: frac(&correct),
        disc_agreement: frac(&agree),
        steps: per_skill(&lived),
        visited,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// One skill's rollout replayed step by step: the clamped score reads the observation each
    /// action leads to, the unclamped one the observation acted in.
    #[test]
    fn discriminator_scores_clamp_the_next_observation() {
        let text = "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [8]\n[diayn]\nnum_skills = 3\n[train]\neval_max_steps = 6\n";
        let mut config = Config::parse(text, "t", &[]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let policy = PolicyShape::new(17, 3, 6, &[8], 4);
        let mut params = vec![0.0; policy.num_params()];
        policy.net.init(&mut params, &mut rng);
        let mut disc = Discriminator::new(17, 3, &[8], 0.0, &mut rng);
        disc.params.iter_mut().for_each(|p| *p *= 6.0);

        // The rollout by hand: log q(2|s) of each state acted in, and of each state reached.
        let mut env = Env::new(&config.env).unwrap();
        env.seed(9u64.wrapping_mul(7919));
        let mut obs = vec![0.0f64; 17];
        env.reset(&mut obs);
        let log_q = |o: &[f64]| {
            let (mut c, mut p) = (Cache::default(), Vec::new());
            disc.log_probabilities(&o.iter().map(|&v| v as f32).collect::<Vec<_>>(), &mut c, &mut p);
            p[2]
        };
        let (mut acted, mut reached) = (Vec::new(), Vec::new());
        for _ in 0..6 {
            let o32: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
            let mut act = vec![0.0f32; 6];
            policy.act_greedy(
                &params,
                &o32,
                &[2],
                None,
                &mut Cache::default(),
                &mut GreedyScratch::default(),
                &mut act,
            );
            acted.push(log_q(&obs));
            env.step(&act.iter().map(|&v| v as f64).collect::<Vec<_>>(), &mut obs).unwrap();
            reached.push(log_q(&obs));
        }
        // A clamp between the reached values, so it binds on some steps only.
        let mut sorted = reached.clone();
        sorted.sort_by(f32::total_cmp);
        assert!(sorted[2] < sorted[3]);
        let clamp = (sorted[2] + sorted[3]) / 2.0;
        config.retrain.log_q_min = Some(clamp);
        let log_p_z = disc.log_p_z();
        let clamped: f64 = reached.iter().map(|&q| (q.max(clamp) - log_p_z) as f64).sum();
        let raw: f64 = acted.iter().map(|&q| (q - log_p_z) as f64).sum();

        let spec = EvalSpec { skills: &[2], tasks: &[], discs: &[&disc], episodes: 1, record: false, critic: None };
        let r = evaluate(&config, &policy, &params, &spec, 9).unwrap();
        assert!((r.disc_return[0][0] - clamped).abs() < 1e-4, "{} vs {clamped}", r.disc_return[0][0]);
        assert!((r.disc_return_unclamped[0][0] - raw).abs() < 1e-4, "{} vs {raw}", r.disc_return_unclamped[0][0]);
        assert!((clamped - raw).abs() > 1e-2, "the two scores differ here");
    }

    /// `train.eval_action = "heaviest"` ignores the critic: the same rollouts as no critic at all;
    /// the default acts by the critic, and here that changes the returns.
    #[test]
    fn eval_action_chooses_between_the_critic_and_the_heaviest_component() {
        let text = "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [8]\n[diayn]\nnum_skills = 3\n[train]\neval_max_steps = 20\n";
        let mut config = Config::parse(text, "t", &[]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let policy = PolicyShape::new(17, 3, 6, &[8], 4);
        let mut params = vec![0.0; policy.num_params()];
        policy.net.init(&mut params, &mut rng);
        let q = common::nets::nn::Mlp::new(23, 3, &[8], 1);
        let mut q_params = vec![0.0; q.num_params()];
        q.init(&mut q_params, &mut rng);
        let qs = [q_params];
        let run = |config: &Config, critic: Option<common::nets::policy::Critic>| {
            let spec = EvalSpec { skills: &[0, 1, 2], tasks: &[], discs: &[], episodes: 1, record: false, critic };
            evaluate(config, &policy, &params, &spec, 5).unwrap().env_return
        };
        let critic = || Some(common::nets::policy::Critic { net: &q, params: &qs });
        let (by_critic, heaviest) = (run(&config, critic()), run(&config, None));
        assert_ne!(by_critic, heaviest);
        config.train.eval_action = common::config::EvalAction::Heaviest;
        assert_eq!(run(&config, critic()), heaviest);
    }
}
