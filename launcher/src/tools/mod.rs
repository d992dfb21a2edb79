//! The commands that look at one run, log or checkpoint: act, discriminate, evaluate, inspect,
//! plot, render, replay (`resimulate`), env-replay and rollout.

pub mod act;
pub mod discriminate;
pub mod env_replay;
pub mod evaluate;
pub mod inspect;
pub mod plot;
pub mod render;
pub mod resimulate;
pub mod rollout;
