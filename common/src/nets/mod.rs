//! The networks: MLPs and Adam on faer (`nn`), the policy's Gaussian-mixture head (`gmm`), the
//! skill-conditioned policy and its critics for inference (`policy`), and finite-difference
//! gradient checks (`gradcheck`, tests only).

pub mod gmm;
#[cfg(any(test, feature = "gradcheck"))]
pub mod gradcheck;
pub mod nn;
pub mod policy;
