//! The actor side: stepping environments under a policy. `worker` is the env loop; its two drivers
//! are `process` (an actor process of the distributed mode) and `inline` (the single-process mode,
//! which runs the learner's run loop in the same thread); `rollout` runs whole random-policy
//! episodes.

pub mod inline;
pub mod process;
pub mod rollout;
pub mod worker;
