//! The simulated world: the MuJoCo environments (`env`), the HERF task rewards (`tasks`) and
//! MuJoCo's own log file (`mujoco_log`).

pub mod env;
pub mod mujoco_log;
pub mod tasks;
