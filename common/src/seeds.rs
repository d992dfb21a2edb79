//! Every seed the system derives from a config's `seed`, in one place and by name, so that two
//! random streams never share a seed by accident and a reader sees where each one comes from.
//! The formulas are the ones the runs have always used (changing one changes every result).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// ChaCha stream numbers of the learner's generators.
pub mod streams {
    /// Network initialisation.
    pub const INIT: u64 = 1;
    /// Minibatch sampling.
    pub const REPLAY: u64 = 2;
    /// The SAC update's own sampling (shifted into its seed, not a ChaCha stream).
    pub const POLICY_UPDATE: u64 = 3;
    /// The single-process actor loop.
    pub const ACTOR: u64 = 4;
    /// Validation and skill scoring.
    pub const EVAL: u64 = 6;
}

/// The ChaCha stream the actor loop draws actions and skills from.
pub const ACTOR_LOOP_STREAM: u64 = 7;

/// A generator on stream `stream` of `seed`.
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Actor loop `actor_id` of a run: the single-process mode's one loop is actor 0, so a
/// distributed run's actor 0 steps the same envs with the same noise. A restarted actor process
/// continues its loop from the state the learner kept (`common::ipc::policy_lag`), not from a seed.
pub fn actor_loop(seed: u64, actor_id: u32) -> u64 {
    seed ^ (streams::ACTOR << 40) ^ ((actor_id as u64) << 20)
}

/// Reset noise of env `i` of an actor loop seeded with `actor_seed`.
pub fn env_reset(actor_seed: u64, i: usize) -> u64 {
    actor_seed.wrapping_mul(1_000_003).wrapping_add(i as u64)
}

/// The replay sampler of a learner that has taken `updates` updates (a checkpoint from before
/// the streams were saved continues on it).
pub fn replay(seed: u64, updates: u64) -> ChaCha8Rng {
    stream_rng(seed ^ updates, streams::REPLAY)
}

/// The SAC update's seed after `updates` updates.
pub fn sac_update(seed: u64, updates: u64) -> u64 {
    seed ^ updates ^ (streams::POLICY_UPDATE << 32)
}

/// Validation after epoch `epoch`.
pub fn validation(seed: u64, epoch: u64) -> u64 {
    seed ^ (streams::EVAL << 40) ^ epoch
}

/// Scoring every skill of a pre-trained policy (fine-tuning's skill selection).
pub fn skill_scoring(seed: u64) -> u64 {
    seed ^ (streams::EVAL << 40) ^ 0xF1
}

/// Reset noise of validation episode `i` of an evaluation seeded with `eval_seed`.
pub fn eval_env(eval_seed: u64, i: usize) -> u64 {
    eval_seed.wrapping_mul(7919).wrapping_add(i as u64)
}

/// The reward profiles' random states and lines.
pub fn profile(seed: u64) -> u64 {
    seed ^ 0x9E0F_11E5
}
