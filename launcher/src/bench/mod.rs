//! The `bench-*` commands: what each part of the system costs on this machine.

pub mod env;
pub mod learner;
pub mod learning;
pub mod resume;
pub mod transport;
