//! The actor's env loop: E environments stepped together under the skill-conditioned policy
//! (one batched inference per step), a skill per episode — drawn uniformly from the run's skills
//! (`Plan::skills`: all of them, or the fine-tuned ones), or taken in turn in mode
//! `distill` so every skill gets its share of the data — every step emitted as a `Transition`
//! with the reward of that skill's task. The single-process mode and the actor process run this
//! same loop.

use common::config::Config;
pub use common::ipc::actor_state::{ActorState, SlotState};
use common::ipc::wire::Transition;
use common::nets::nn::Cache;
use common::nets::policy::PolicyShape;
use common::plan::Plan;
use common::sim::env::{Env, EnvError};
use common::sim::tasks::{Task, TaskError};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Why an actor loop cannot start on a config.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Task(#[from] TaskError),
    #[error("mode {0}: finetune.assignment is empty (the launcher fills it in)")]
    NoSkills(&'static str),
}

struct Slot {
    env: Env,
    obs: Vec<f64>,
    skill: u32,
    task: Task,
    episode_id: u64,
}

pub struct ActorLoop {
    actor_id: u32,
    /// The skills, their tasks, the policy's shape.
    plan: Plan,
    episodes_started: u64,
    /// Transitions still to act uniformly at random (`sac.random_steps`).
    random_left: usize,
    slots: Vec<Slot>,
    rng: ChaCha8Rng,
    obs_batch: Vec<f32>,
    skill_batch: Vec<u16>,
    actions: Vec<f32>,
    action_f64: Vec<f64>,
    cache: Cache,
}

impl ActorLoop {
    /// `seed` should differ between actors; env resets and action noise derive from it. A
    /// fine-tuning config must have its skill assignment filled in (`learner::objective::finetune::resolve`).
    pub fn new(config: &Config, actor_id: u32, seed: u64) -> Result<Self, LoopError> {
        common::nets::nn::flush_denormals();
        let envs = config.train.envs_per_actor;
        let mut slots = Vec::with_capacity(envs);
        for i in 0..envs {
            let mut env = Env::new(&config.env)?;
            env.seed(common::seeds::env_reset(seed, i));
            slots.push(Slot { obs: vec![0.0; env.obs_dim()], env, skill: 0, task: Task::Env, episode_id: 0 });
        }
        let (o, a) = (slots[0].env.obs_dim(), slots[0].env.act_dim());
        let plan = Plan::new(config)?;
        if plan.skills.is_empty() {
            return Err(LoopError::NoSkills(config.mode.name()));
        }
        let rng = common::seeds::stream_rng(seed, common::seeds::ACTOR_LOOP_STREAM);
        let mut actor = ActorLoop {
            actor_id,
            plan,
            episodes_started: actor_id as u64,
            random_left: config.sac.random_steps,
            slots,
            rng,
            obs_batch: vec![0.0; envs * o],
            skill_batch: vec![0; envs],
            actions: vec![0.0; envs * a],
            action_f64: vec![0.0; a],
            cache: Cache::default(),
        };
        for i in 0..envs {
            actor.start_episode(i, 0);
        }
        Ok(actor)
    }

    pub fn policy(&self) -> &PolicyShape {
        &self.plan.policy
    }

    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    fn start_episode(&mut self, i: usize, episode_id: u64) {
        let plan = &self.plan;
        let k = match plan.skills_in_turn {
            true => (self.episodes_started % plan.skills.len() as u64) as usize,
            false => self.rng.random_range(0..plan.skills.len()),
        };
        self.episodes_started += 1;
        let slot = &mut self.slots[i];
        slot.env.reset(&mut slot.obs);
        slot.skill = plan.skills[k];
        slot.task = plan.tasks[k];
        slot.episode_id = episode_id;
    }

    /// Steps every env once with actions sampled from the policy `params` (version `version`),
    /// calling `emit` with each transition in env order.
    pub fn step(&mut self, params: &[f32], version: u64, mut emit: impl FnMut(&Transition)) -> Result<(), EnvError> {
        let (o, a) = (self.plan.policy.obs_dim(), self.plan.policy.act_dim());
        for (i, slot) in self.slots.iter().enumerate() {
            for (dst, src) in self.obs_batch[i * o..][..o].iter_mut().zip(&slot.obs) {
                *dst = *src as f32;
            }
            self.skill_batch[i] = slot.skill as u16;
        }
        if self.random_left > 0 {
            self.random_left = self.random_left.saturating_sub(self.slots.len());
            self.actions.iter_mut().for_each(|a| *a = self.rng.random_range(-1.0..=1.0));
        } else {
            self.plan.policy.act(
                params,
                &self.obs_batch,
                &self.skill_batch,
                false,
                &mut self.rng,
                &mut self.cache,
                &mut self.actions,
            );
        }

        for i in 0..self.slots.len() {
            let mut t = Transition {
                actor_id: self.actor_id,
                env_index: i as u32,
                policy_version: version,
                ..Default::default()
            };
            let slot = &mut self.slots[i];
            t.episode_id = slot.episode_id;
            t.skill = slot.skill;
            t.step = slot.env.elapsed_steps();
            t.obs[..o].copy_from_slice(&self.obs_batch[i * o..][..o]);
            t.action[..a].copy_from_slice(&self.actions[i * a..][..a]);
            if t.step == 0 {
                // Nothing has stepped the env since its reset: this is the episode's start state.
                let (qpos, qvel) = (slot.env.qpos(), slot.env.qvel());
                t.reset_state[..qpos.len()].copy_from_slice(qpos);
                t.reset_state[qpos.len()..][..qvel.len()].copy_from_slice(qvel);
            }
            for (d, s) in self.action_f64.iter_mut().zip(&self.actions[i * a..][..a]) {
                *d = *s as f64;
            }
            let step = slot.env.step(&self.action_f64, &mut slot.obs)?;
            let task_reward = slot.task.step_reward(&slot.env, step.reward, &self.action_f64);
            for (d, s) in t.next_obs[..o].iter_mut().zip(&slot.obs) {
                *d = *s as f32;
            }
            t.env_reward = step.reward as f32;
            t.task_reward = task_reward as f32;
            t.terminated = step.terminated as u8;
            t.truncated = step.truncated as u8;
            emit(&t);
            if step.terminated || step.truncated {
                let next_id = slot.episode_id + 1;
                self.start_episode(i, next_id);
            }
        }
        Ok(())
    }

    pub fn snapshot(&self) -> ActorState {
        ActorState {
            slots: self
                .slots
                .iter()
                .map(|s| SlotState {
                    env: s.env.snapshot(),
                    obs: s.obs.clone(),
                    skill: s.skill,
                    task: s.task.name().to_string(),
                    episode_id: s.episode_id,
                })
                .collect(),
            rng: self.rng.clone(),
            episodes_started: self.episodes_started,
            random_left: self.random_left,
        }
    }

    /// Continues from `state` (taken from a loop of `config`, checked as the learner checks a
    /// checkpoint's: `ActorState::check`): the next steps give the transitions the snapshotted loop
    /// would have given.
    pub fn restore(&mut self, state: &ActorState, config: &Config) -> Result<(), String> {
        state.check(config, &self.plan.skills)?;
        for (slot, s) in self.slots.iter_mut().zip(&state.slots) {
            slot.env.restore(&s.env).map_err(|e| e.to_string())?;
            slot.obs.copy_from_slice(&s.obs);
            slot.skill = s.skill;
            slot.task = Task::from_name(&s.task, config.env.kind).map_err(|e| e.to_string())?;
            slot.episode_id = s.episode_id;
        }
        self.rng = state.rng.clone();
        self.episodes_started = state.episodes_started;
        self.random_left = state.random_left;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::Config;
    use rand::SeedableRng;

    fn config(envs: usize) -> Config {
        let text = format!(
            "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [16]\n[train]\nenvs_per_actor = {envs}\n"
        );
        Config::parse(&text, "t", &[]).unwrap()
    }

    #[test]
    fn transitions_chain_and_episodes_keep_one_skill() {
        let cfg = config(2);
        let mut actor = ActorLoop::new(&cfg, 3, 42).unwrap();
        let mut params = vec![0.0; actor.policy().num_params()];
        actor.policy().net.init(&mut params, &mut ChaCha8Rng::seed_from_u64(0));
        let mut seen: Vec<Transition> = Vec::new();
        for _ in 0..1001 {
            actor.step(&params, 9, |t| seen.push(*t)).unwrap();
        }
        assert_eq!(seen.len(), 2002);
        for env in 0..2u32 {
            let ts: Vec<_> = seen.iter().filter(|t| t.env_index == env).collect();
            for w in ts.windows(2) {
                if w[0].truncated == 0 {
                    assert_eq!(w[1].obs, w[0].next_obs, "next_obs feeds the next step");
                    assert_eq!((w[1].skill, w[1].episode_id, w[1].step), (w[0].skill, w[0].episode_id, w[0].step + 1));
                } else {
                    assert_eq!((w[1].episode_id, w[1].step), (w[0].episode_id + 1, 0));
                }
            }
            assert_eq!(ts[999].truncated, 1);
            assert!(ts.iter().all(|t| t.actor_id == 3 && t.policy_version == 9 && t.skill < 50));
            assert!(ts.iter().all(|t| t.action[..6].iter().all(|a| a.abs() <= 1.0)));
        }
    }

    #[test]
    fn random_steps_act_uniformly_whatever_the_policy() {
        let cfg = Config::parse(&format!("{}random_steps = 6\n", config(2).to_toml()), "t", &[]);
        let cfg = cfg.unwrap_or_else(|_| {
            let mut c = config(2);
            c.sac.random_steps = 6;
            c
        });
        assert_eq!(cfg.sac.random_steps, 6);
        let actions = |init_seed: u64| {
            let mut actor = ActorLoop::new(&cfg, 0, 42).unwrap();
            let mut params = vec![0.0; actor.policy().num_params()];
            actor.policy().net.init(&mut params, &mut ChaCha8Rng::seed_from_u64(init_seed));
            let mut seen = Vec::new();
            for _ in 0..4 {
                actor.step(&params, 0, |t| seen.push(t.action[..6].to_vec())).unwrap();
            }
            seen
        };
        let (a, b) = (actions(0), actions(1));
        // 2 envs: 3 steps × 2 transitions at random, the same for any policy; then the policy's own.
        assert_eq!(a[..6], b[..6]);
        assert_ne!(a[6..], b[6..]);
        assert!(a[..6].iter().flatten().all(|v| v.abs() <= 1.0));
        assert!(a[..6].iter().flatten().any(|v| v.abs() > 0.9), "uniform over [−1, 1], not a narrow policy");
    }
}
