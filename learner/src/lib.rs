//! The learner side: replay, SAC, DIAYN's discriminator, evaluation, what stages load from earlier
//! stages (`stored`), the learner's checkpoint, and the run loop (`run`) that both the learner
//! process and the single-process mode (`actor::inline`) drive.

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
pub mod stored;
