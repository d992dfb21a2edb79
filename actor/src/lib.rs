//! The actor side: stepping environments under a policy. `worker` is the env loop the actor
//! process and the single-process mode run; `rollout` runs whole random-policy episodes.

pub mod process;
pub mod rollout;
pub mod worker;
