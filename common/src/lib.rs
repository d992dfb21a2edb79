//! What every process of the system shares, in four parts and the run's definition:
//! - `sim`: the MuJoCo environments and the HERF task rewards;
//! - `nets`: the networks, the policy and Adam;
//! - `stats`: rliable's estimators over runs;
//! - `ipc` and `logs`: the transport between processes and its payloads; the MCAP log,
//!   TensorBoard and the console;
//! - a run's definition and files: `config`, `mode`, `plan`, `seeds`, `metrics`, `checkpoint`, `files`.

pub mod checkpoint;
pub mod config;
pub mod files;
pub mod ipc;
pub mod logs;
pub mod metrics;
pub mod mode;
pub mod nets;
pub mod paths;
pub mod plan;
pub mod seeds;
pub mod sim;
pub mod stats;
