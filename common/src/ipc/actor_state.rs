//! What a resumable checkpoint keeps of an actor loop (`actor::worker::ActorLoop::snapshot`): each
//! env's episode in progress and the loop's generators and counters. Here, not in `actor`, because
//! the learner's run state stores it.

use rand_chacha::ChaCha8Rng;

use crate::sim::env::EnvState;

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
