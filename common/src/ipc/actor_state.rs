//! What a resumable checkpoint keeps of an actor loop (`actor::worker::ActorLoop::snapshot`): each
//! env's episode in progress and the loop's generators and counters. Here, not in `actor`, because
//! the learner's run state stores it.

use rand_chacha::ChaCha8Rng;

use crate::config::Config;
use crate::sim::env::{Env, EnvState};
use crate::sim::tasks::Task;

/// One env's episode in progress, as `ActorLoop::snapshot` saves it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SlotState {
    pub env: EnvState,
    pub obs: Vec<f64>,
    pub skill: u32,
    pub task: String,
    pub episode_id: u64,
}

/// Everything an actor loop's next steps depend on but the policy: each env's episode, the
/// action-noise and skill generator, the warm-up and episode counters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActorState {
    pub slots: Vec<SlotState>,
    pub rng: ChaCha8Rng,
    pub episodes_started: u64,
    pub random_left: usize,
}

impl ActorState {
    /// Whether this state can be an actor loop of `config` drawing `skills` (its plan's): one slot
    /// per env, each a state the env accepts, with an observation of the env's size and finite
    /// values, one of the skills and a known task. The learner checks a checkpoint's states with
    /// this before any actor starts, so a damaged one is one line instead of an actor that fails
    /// its restarts; an actor loop checks what it restores with it too.
    pub fn check(&self, config: &Config, skills: &[u32]) -> Result<(), String> {
        let envs = config.train.envs_per_actor;
        if self.slots.len() != envs {
            return Err(format!("{} envs, the config {envs}", self.slots.len()));
        }
        let mut env = Env::new(&config.env).map_err(|e| e.to_string())?;
        for (i, s) in self.slots.iter().enumerate() {
            env.restore(&s.env).map_err(|e| format!("env {i}: {e}"))?;
            if s.obs.len() != env.obs_dim() {
                return Err(format!("env {i}: observation of {} values, the env has {}", s.obs.len(), env.obs_dim()));
            }
            if let Some(v) = s.obs.iter().find(|v| !v.is_finite()) {
                return Err(format!("env {i}: observation value {v} is not a finite number"));
            }
            if !skills.contains(&s.skill) {
                return Err(format!("env {i}: skill {} is not one of the run's {} skills", s.skill, skills.len()));
            }
            Task::from_name(&s.task, config.env.kind).map_err(|e| format!("env {i}: {e}"))?;
        }
        Ok(())
    }
}
