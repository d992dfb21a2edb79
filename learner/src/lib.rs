//! The learner side: replay, SAC, DIAYN's discriminator, evaluation and checkpoints, and the
//! single-process run loop that drives an actor loop and the learner together.

pub mod agent;
pub mod bench;
pub mod checkpoint;
pub mod curriculum;
pub mod diayn;
pub mod distill;
pub mod eval;
pub mod process;
pub mod profile;
pub mod replay;
pub mod run;
pub mod sac;
pub mod skills;
