//! The actor process of the distributed mode: runs the env loop with the newest weights the
//! learner broadcast and sends every transition over iceoryx2 (waiting whenever the learner's
//! queue for it is full). Exits on SIGINT/SIGTERM.
//!
//! With `CLAD_SEND_LOG=FILE` set, every transition iceoryx2 has accepted is appended to FILE as
//! `actor episode step`, one write per line, so a test can compare what an actor killed with
//! SIGKILL had handed over with what reached the learner.

use std::io::Write;
use std::path::Path;
use std::time::Duration;

use common::config::Config;
use common::transport::ActorPorts;

use crate::worker::ActorLoop;

/// Why an actor process stopped.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error(transparent)]
    Config(#[from] common::config::ConfigError),
    #[error(transparent)]
    Transport(#[from] common::transport::TransportError),
    #[error(transparent)]
    Env(#[from] common::env::EnvError),
    #[error("CLAD_SEND_LOG {path}: {reason}")]
    SendLog { path: String, reason: std::io::Error },
}

/// `incarnation` counts restarts of this actor id, `generation` the run's resumes: they keep
/// episode ids and seeds unique over the whole run.
pub fn run_actor(
    dir: &Path,
    namespace: &str,
    actor_id: u32,
    generation: u32,
    incarnation: u32,
) -> Result<(), ActorError> {
    let config = Config::load(&dir.join("config.toml"), &[])?;
    let ports = ActorPorts::open(namespace, actor_id)?;
    common::say!("actor {actor_id} incarnation {incarnation} pid {}", std::process::id());
    let (generation, incarnation) = (generation as u64, incarnation as u64);
    let seed = common::seeds::actor_process(config.seed, actor_id, incarnation, generation);
    let mut actor = ActorLoop::new(&config, actor_id, seed)?;
    actor.set_episode_base((generation << 48) | (incarnation << 32));
    if incarnation > 0 || generation > 0 {
        actor.skip_random_steps();
    }
    let mut params = Vec::new();
    let mut version = loop {
        if let Some(v) = ports.newest_weights(&mut params)? {
            break v;
        }
        if ports.node.wait(Duration::from_millis(1)).is_err() {
            return Ok(());
        }
    };
    let send_log_path = std::env::var_os("CLAD_SEND_LOG").map(std::path::PathBuf::from);
    let send_log_error = |reason| ActorError::SendLog {
        path: send_log_path.as_deref().unwrap_or(Path::new("")).display().to_string(),
        reason,
    };
    let mut send_log = match &send_log_path {
        Some(path) => Some(std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(send_log_error)?),
        None => None,
    };
    let mut fresh = Vec::with_capacity(actor.num_envs());
    loop {
        if let Some(v) = ports.newest_weights(&mut params)? {
            version = v;
        }
        fresh.clear();
        actor.step(&params, version, |t| fresh.push(*t))?;
        for t in &fresh {
            ports.send(t)?;
            if let Some(log) = &mut send_log {
                let line = format!("{} {} {}\n", t.actor_id, t.episode_id, t.step);
                log.write_all(line.as_bytes()).map_err(send_log_error)?;
            }
        }
        if ports.node.wait(Duration::ZERO).is_err() {
            return Ok(());
        }
    }
}
