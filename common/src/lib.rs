//! What every process of the system shares: the MuJoCo environments and the task rewards.

pub mod env;
pub mod mujoco_log;
pub mod tasks;
