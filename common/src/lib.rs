//! What every process of the system shares: the MuJoCo environments and the task rewards.

pub mod checkpoint;
pub mod config;
pub mod env;
pub mod gmm;
pub mod gradcheck;
pub mod mcap_log;
pub mod mujoco_log;
pub mod nn;
pub mod policy;
pub mod tasks;
pub mod transport;
pub mod wire;
