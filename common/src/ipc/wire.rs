//! Payload types and service names of the actor ⇄ learner transport (iceoryx2 shared memory),
//! also used by the single-process loop. Plain `#[repr(C)]` data with fixed-size arrays, so they
//! live in shared memory as they are, with no serialisation.
//!
//! Services of a run, all under its namespace `clad/<ns>/`:
//! - `transitions/<actor id>`: an actor → the learner, one `SentTransition` per env step (the
//!   transition and its place in the run's fixed order, `common::ipc::policy_lag`); no safe overflow (a
//!   full learner buffer makes the actor wait, never overwrites).
//! - `states/<actor id>`: an actor → the learner, the actor loop's state before each of its
//!   batches (JSON of `ActorState`, an `ActorStateHeader`): what a checkpoint keeps of the actor
//!   and what a restarted actor continues from.
//! - `resume/<actor id>`: learner → actor, the state to continue from (history 1): the newest
//!   the learner holds before the first batch it still needs from that actor.
//! - `weights`: learner → actors, the policy parameters as one `[f32]` slice with a
//!   `WeightsHeader`; every version actors may still need stays in the history.

use iceoryx2::prelude::ZeroCopySend;

/// Largest observation of any env/layout (ant with the thesis's v1 layout).
pub const MAX_OBS: usize = 111;
/// Largest action of any env (ant).
pub const MAX_ACT: usize = 8;
/// Largest MuJoCo state qpos ++ qvel of any env (ant: 15 + 14).
pub const MAX_STATE: usize = 29;

/// One environment step as an actor saw it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("clad::TransitionV2")]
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
    /// At step 0 only (zero otherwise): qpos ++ qvel after the reset, the state the episode
    /// started from — what `launcher replay` re-simulates it from.
    pub reset_state: [f64; MAX_STATE],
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
            reset_state: [0.0; MAX_STATE],
        }
    }
}

/// Most actor processes one run can have.
pub const MAX_ACTORS: usize = 16;

/// User header of a weights sample.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("clad::WeightsHeaderV2")]
pub struct WeightsHeader {
    /// Learner updates done when these weights were taken: the policy version the transitions
    /// acted with record.
    pub version: u64,
    /// Transitions the learner had taken: what the schedule names versions by.
    pub taken: u64,
}

/// A transition as an actor sends it: its actor's batch number and its place in the batch.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("clad::SentTransitionV1")]
pub struct SentTransition {
    pub local_batch: u64,
    pub index: u32,
    pub _pad: u32,
    pub t: Transition,
}

/// User header of an actor state (actor → learner) or a resume point (learner → actor).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("clad::ActorStateHeaderV1")]
pub struct ActorStateHeader {
    /// The actor's batch this state comes before.
    pub local_batch: u64,
    /// Resume only: 1 = no state, start the actor loop from its seed.
    pub fresh: u64,
}

/// Service names of one run.
pub fn service_name(namespace: &str, what: &str) -> String {
    format!("clad/{namespace}/{what}")
}

impl Transition {
    /// The layout before `reset_state` was added: 968 bytes, read from old MCAP logs.
    pub const V1_BYTES: usize = std::mem::offset_of!(Transition, reset_state);

    /// The struct's bytes as they sit in memory (little-endian on every supported target): what a
    /// resumable checkpoint keeps of transitions not yet taken.
    pub fn as_bytes(&self) -> &[u8] {
        // SAFETY: Transition is repr(C), Copy, made of integers, floats and explicit padding
        // bytes, so every byte is initialised.
        unsafe { std::slice::from_raw_parts(self as *const Self as *const u8, std::mem::size_of::<Self>()) }
    }

    /// Whether this transition can be one of a run of `plan` with `actors` actors of `envs` envs
    /// each: its actor, env and skill exist, and its observations and action are finite. Checked
    /// where transitions are read back from a file (a checkpoint's pending ones).
    pub fn check(&self, plan: &crate::plan::Plan, actors: u64, envs: usize) -> Result<(), String> {
        if self.actor_id as u64 >= actors || self.env_index as usize >= envs {
            return Err(format!(
                "actor {} env {}: not one of the run's {actors} × {envs}",
                self.actor_id, self.env_index
            ));
        }
        if !plan.skills.contains(&self.skill) {
            return Err(format!("skill {} is not one of the run's {} skills", self.skill, plan.skills.len()));
        }
        let (o, a) = (plan.policy.obs_dim(), plan.policy.act_dim());
        let values = self.obs[..o].iter().chain(&self.next_obs[..o]).chain(&self.action[..a]);
        if let Some(v) = values.copied().find(|v| !v.is_finite()) {
            return Err(format!("value {v} is not a finite number"));
        }
        Ok(())
    }

    /// `as_bytes`'s inverse; also reads the first `V1_BYTES` of the old layout (no reset state).
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != std::mem::size_of::<Self>() && bytes.len() != Self::V1_BYTES {
            return None;
        }
        let mut t = Transition::default();
        // SAFETY: at most the struct's size, and every bit pattern is a valid Transition
        // (integers and floats).
        unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), &mut t as *mut Self as *mut u8, bytes.len()) };
        Some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_fixed() {
        // Old MCAP logs (`x-clad-transition-v1`) hold the first 968 bytes; a change to them must
        // keep reading those.
        assert_eq!(std::mem::size_of::<Transition>(), 968 + 29 * 8);
        assert_eq!(Transition::V1_BYTES, 968);
        assert_eq!(std::mem::offset_of!(Transition, obs), 24);
        assert_eq!(std::mem::offset_of!(Transition, action), 24 + 444);
        assert_eq!(std::mem::offset_of!(Transition, next_obs), 24 + 444 + 32);
        assert_eq!(std::mem::offset_of!(Transition, env_reward), 944);
        assert_eq!(std::mem::offset_of!(Transition, terminated), 952);
        assert_eq!(std::mem::offset_of!(Transition, policy_version), 960);
    }

    #[test]
    fn bytes_round_trip() {
        let mut t =
            Transition { actor_id: 2, episode_id: 7, skill: 3, task_reward: 1.5, terminated: 1, ..Default::default() };
        t.obs[5] = -2.0;
        t.reset_state[28] = 0.5;
        assert_eq!(Transition::from_bytes(t.as_bytes()), Some(t));
        assert_eq!(Transition::from_bytes(&t.as_bytes()[..968]), Some(Transition { reset_state: [0.0; 29], ..t }));
        assert_eq!(Transition::from_bytes(&[0u8; 3]), None);
    }
}
