//! Experiment runs: one run inline or with actor processes (`experiment`, `supervise`), independent
//! runs of one config (`jobs`), a sweep over settings (`sweep`), and their progress lines (`progress`).

pub mod experiment;
pub mod jobs;
pub mod progress;
pub mod supervise;
pub mod sweep;
