//! Payload types that cross process boundaries (and the single-process loop, which uses the same
//! types). Plain `#[repr(C)]` data with fixed-size arrays, so they can live in shared memory as is.

/// Largest observation of any env/layout (ant with the thesis's v1 layout).
pub const MAX_OBS: usize = 111;
/// Largest action of any env (ant).
pub const MAX_ACT: usize = 8;

/// One environment step as an actor saw it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    pub actor_id: u32,
    pub env_index: u32,
    /// Per actor and env, counting from 0.
    pub episode_id: u64,
    /// Step within the episode, from 0.
    pub step: u32,
    pub skill: u32,
    pub obs: [f32; MAX_OBS],
    pub action: [f32; MAX_ACT],
    pub next_obs: [f32; MAX_OBS],
    /// The env's own reward (times its reward scale).
    pub env_reward: f32,
    /// The configured task's reward (equals env_reward for task "env").
    pub task_reward: f32,
    pub terminated: u8,
    pub truncated: u8,
    pub _pad: [u8; 6],
    /// Version of the policy weights that chose the action.
    pub policy_version: u64,
}

impl Default for Transition {
    fn default() -> Self {
        Transition {
            actor_id: 0,
            env_index: 0,
            episode_id: 0,
            step: 0,
            skill: 0,
            obs: [0.0; MAX_OBS],
            action: [0.0; MAX_ACT],
            next_obs: [0.0; MAX_OBS],
            env_reward: 0.0,
            task_reward: 0.0,
            terminated: 0,
            truncated: 0,
            _pad: [0; 6],
            policy_version: 0,
        }
    }
}
