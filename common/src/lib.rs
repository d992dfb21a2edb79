//! What every process of the system shares: the MuJoCo environments and the task rewards.

pub mod env;
pub mod gmm;
pub mod mujoco_log;
pub mod nn;
pub mod tasks;
