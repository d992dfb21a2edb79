//! The actor process of the distributed mode: runs the env loop and sends every transition over
//! iceoryx2 (waiting whenever the learner's queue for it is full). Which weights each batch is
//! acted with is fixed by the run's schedule (`common::ipc::policy_lag`): the actor waits for that
//! version, never acting with a newer or an older one. Before each batch it sends its loop's state
//! to the learner, which keeps it for checkpoints and hands it to a restarted actor (the `resume`
//! service), so a killed actor continues exactly where the run needs it. Exits on SIGINT/SIGTERM.
//!
//! With `CLAD_SEND_LOG=FILE` set, every transition iceoryx2 has accepted is appended to FILE as
//! `actor episode step`, one write per line, so a test can compare what an actor killed with
//! SIGKILL had handed over with what reached the learner.

use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::time::Duration;

use common::config::Config;
use common::ipc::policy_lag::Schedule;
use common::ipc::transport::ActorPorts;
use common::ipc::wire::SentTransition;

use crate::worker::{ActorLoop, ActorState};

/// Why an actor process stopped.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error(transparent)]
    Config(#[from] common::config::ConfigError),
    #[error(transparent)]
    Transport(#[from] common::ipc::transport::TransportError),
    #[error(transparent)]
    Env(#[from] common::sim::env::EnvError),
    #[error(transparent)]
    Loop(#[from] crate::worker::LoopError),
    #[error("CLAD_SEND_LOG {path}: {reason}")]
    SendLog { path: String, reason: std::io::Error },
    #[error("the learner's resume point for batch {batch}: {reason}")]
    Resume { batch: u64, reason: String },
}

/// The policy versions this actor will act with that have arrived: (transitions taken, updates,
/// parameters), oldest first.
#[derive(Default)]
struct Versions {
    kept: VecDeque<(u64, u64, Vec<f32>)>,
    /// The newest version seen (kept or not).
    newest: Option<u64>,
}

impl Versions {
    /// Keeps `taken` if one of this actor's batches from global batch `from` on acts with it.
    fn offer(&mut self, schedule: &Schedule, from: u64, taken: u64, updates: u64, params: &[f32]) {
        self.saw(taken);
        let mut g = from;
        while schedule.version(g) < taken {
            g += schedule.actors;
        }
        if schedule.version(g) == taken && !self.kept.iter().any(|(t, _, _)| *t == taken) {
            self.kept.push_back((taken, updates, params.to_vec()));
        }
    }

    /// Notes that version `taken` was published.
    fn saw(&mut self, taken: u64) {
        self.newest = Some(self.newest.map_or(taken, |n| n.max(taken)));
    }

    /// Forgets the versions older than `taken`.
    fn drop_before(&mut self, taken: u64) {
        while self.kept.front().is_some_and(|(t, _, _)| *t < taken) {
            self.kept.pop_front();
        }
    }

    fn find(&self, taken: u64) -> Option<&(u64, u64, Vec<f32>)> {
        self.kept.iter().find(|(t, _, _)| *t == taken)
    }

    /// Whether `taken` can no longer arrive: the learner publishes versions in order, and a newer
    /// one came first (this actor was restarted from a resume point the learner has since left).
    fn lost(&self, taken: u64) -> bool {
        self.find(taken).is_none() && self.newest.is_some_and(|n| n > taken)
    }
}

/// How long a stopped actor still waits for the weights of its next batch.
const STOP_GRACE: Duration = Duration::from_secs(1);

/// `incarnation` counts restarts of this actor id, `generation` the run's resumes (both only for
/// the log: where the actor continues comes from the learner).
pub fn run_actor(
    dir: &Path,
    namespace: &str,
    actor_id: u32,
    actors: u32,
    generation: u32,
    incarnation: u32,
) -> Result<(), ActorError> {
    let config = Config::load(&dir.join("config.toml"), &[])?;
    let schedule = Schedule::new(&config, actors);
    let ports = ActorPorts::open(namespace, actor_id, &schedule)?;
    common::say!("actor {actor_id} incarnation {incarnation} generation {generation} pid {}", std::process::id());
    let mut actor = ActorLoop::new(&config, actor_id, common::seeds::actor_loop(config.seed, actor_id))?;
    let batches = config.total_transitions().div_ceil(schedule.envs);
    let Some(mut local) = wait_for_resume(&ports, &mut actor, &config)? else { return Ok(()) };

    let send_log_path = std::env::var_os("CLAD_SEND_LOG").map(std::path::PathBuf::from);
    let send_log_error = |reason| ActorError::SendLog {
        path: send_log_path.as_deref().unwrap_or(Path::new("")).display().to_string(),
        reason,
    };
    let mut send_log = match &send_log_path {
        Some(path) => Some(common::files::append(path).map_err(send_log_error)?),
        None => None,
    };
    let mut versions = Versions::default();
    let mut fresh = Vec::with_capacity(actor.num_envs());
    let mut stopping = None;
    'batches: loop {
        let g = schedule.global(actor_id, local);
        let state = serde_json::to_vec(&actor.snapshot()).expect("an actor state serialises");
        ports.send_state(local, &state)?;
        if g >= batches {
            // The run needs nothing more of this actor: it ends once the learner has taken its
            // last transition (its queue is then empty), so the launcher sees it finished.
            let end = match local {
                0 => 0,
                _ => ((schedule.global(actor_id, local - 1) + 1) * schedule.envs).min(config.total_transitions()),
            };
            loop {
                ports.weights(|h, _| versions.saw(h.taken))?;
                if versions.newest.is_some_and(|n| n >= end) || ports.node.wait(Duration::from_millis(5)).is_err() {
                    return Ok(());
                }
            }
        }
        let need = schedule.version(g);
        let mut idle = 0u32;
        // After a stop request the actor still steps every batch whose weights arrive within
        // `STOP_GRACE` (the learner, stopped too, publishes no more; its final checkpoint needs
        // the batches acted with weights older than its own), then ends with its state sent.
        if stopping.is_none() && ports.node.wait(Duration::ZERO).is_err() {
            stopping = Some(std::time::Instant::now());
        }
        let (updates, params) = loop {
            ports.weights(|h, p| versions.offer(&schedule, g, h.taken, h.version, p))?;
            if let Some((_, updates, params)) = versions.find(need) {
                break (*updates, params);
            }
            if stopping.is_some_and(|t| t.elapsed() > STOP_GRACE) {
                return Ok(());
            }
            if versions.lost(need) {
                // Restarted from a point the learner has moved past: take the newer one.
                let Some(l) = wait_for_resume(&ports, &mut actor, &config)? else { return Ok(()) };
                local = l;
                continue 'batches;
            }
            // Spin briefly (lockstep waits one update per batch), then sleep in short steps.
            idle += 1;
            let nap = if idle < 50 { Duration::ZERO } else { Duration::from_micros(50) };
            if ports.node.wait(nap).is_err() && stopping.is_none() {
                stopping = Some(std::time::Instant::now());
            }
        };
        fresh.clear();
        actor.step(params, updates, |t| fresh.push(*t))?;
        for (index, t) in fresh.iter().enumerate() {
            ports.send(&SentTransition { local_batch: local, index: index as u32, _pad: 0, t: *t })?;
            if let Some(log) = &mut send_log {
                let line = format!("{} {} {}\n", t.actor_id, t.episode_id, t.step);
                log.write_all(line.as_bytes()).map_err(send_log_error)?;
            }
        }
        local += 1;
        versions.drop_before(schedule.version(schedule.global(actor_id, local)));
    }
}

/// Waits for a resume point of the learner's that this actor has not read yet (at first, the
/// newest), puts the actor loop there and returns the local batch it continues with; none once a
/// stop arrived.
fn wait_for_resume(ports: &ActorPorts, actor: &mut ActorLoop, config: &Config) -> Result<Option<u64>, ActorError> {
    loop {
        if let Some((header, bytes)) = ports.resume()? {
            let batch = header.local_batch;
            if header.fresh == 1 {
                if batch != 0 {
                    return Err(ActorError::Resume { batch, reason: "a fresh start must be batch 0".into() });
                }
                return Ok(Some(0));
            }
            let state: ActorState = serde_json::from_slice(&bytes)
                .map_err(|e| ActorError::Resume { batch, reason: format!("does not decode: {e}") })?;
            actor.restore(&state, config).map_err(|reason| ActorError::Resume { batch, reason })?;
            return Ok(Some(batch));
        }
        if ports.node.wait(Duration::from_millis(1)).is_err() {
            return Ok(None);
        }
    }
}
