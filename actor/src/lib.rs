//! The actor side: stepping environments under a policy. For now a single-env rollout loop with
//! a uniform random policy; the skill-conditioned policy and publishing come with the learner.

pub mod rollout;
