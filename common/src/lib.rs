//! What every process of the system shares: the MuJoCo environments and task rewards, the nets and
//! the policy, configs, checkpoints, the wire types and their transport, and the MCAP log.

pub mod actor_state;
pub mod checkpoint;
pub mod config;
pub mod console;
pub mod env;
pub mod files;
pub mod gmm;
#[cfg(any(test, feature = "gradcheck"))]
pub mod gradcheck;
pub mod mcap_log;
pub mod metrics;
pub mod mode;
pub mod mujoco_log;
pub mod nn;
pub mod plan;
pub mod policy;
pub mod policy_lag;
pub mod seeds;
pub mod stats;
pub mod tasks;
pub mod tensorboard;
pub mod transport;
pub mod wire;
