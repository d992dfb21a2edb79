//! The learner side: replay, SAC, the discriminator network, what each mode adds to SAC
//! (`objective`, a module per mode), evaluation, what stages load from earlier
//! stages (`stored`), the learner's checkpoint, and the run loop (`run`) that both the learner
//! process and the single-process mode (`actor::inline`) drive.

pub mod agent;
pub mod bench;
pub mod checkpoint;
pub mod discriminator;
pub mod episodes;
pub mod epoch;
pub mod eval;
pub mod evaluator;
pub mod objective;
pub mod process;
pub mod profile;
pub mod replay;
pub mod run;
pub mod run_dir;
pub mod sac;
pub mod stored;
