//! The iceoryx2 services of one run (names and payloads in `wire`), opened the same way by the
//! learner and the actors.
//!
//! - transitions (one service per actor): no safe overflow; publishers retry until delivered, so a full learner queue
//!   makes the actor wait (this is the rate limit: the learner takes a transition only when its
//!   updates have caught up) and nothing is ever overwritten. Each publisher pre-allocates
//!   subscribers × `TRANSITION_QUEUE` chunks.
//! - weights: one `[f32]` slice with a `WeightsHeader`, history 1 (a new subscriber gets the newest
//!   weights once the learner's publisher updates its connections), safe overflow (only the newest
//!   matters).
//!
//! Every process of a user runs in that user's own iceoryx2 domain (`domain`): its files in
//! /dev/shm carry the prefix `clad<uid>_`, its node and service directories live in
//! `$TMPDIR/clad<uid>.iceoryx2` (mode 0700, checked), not in iceoryx2's shared defaults
//! (`iox2_`, /tmp/iceoryx2, the global management file mode 0666), where another user could
//! pre-create or truncate files and hang every later run. No iceoryx2 config file is read (one
//! in the working directory would otherwise change the domain). `CLAD_IPC_DOMAIN` names another
//! domain (tests isolate themselves with it). Every set-up step is bounded by `SETUP_TIMEOUT`.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path as StdPath, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::wire::{MAX_ACTORS, Transition, WeightsHeader, service_name};

/// Transitions an actor may have in flight before it waits for the learner.
pub const TRANSITION_QUEUE: usize = 64;

pub type TransitionPublisher = Publisher<ipc::Service, Transition, ()>;
pub type TransitionSubscriber = Subscriber<ipc::Service, Transition, ()>;
pub type WeightsPublisher = Publisher<ipc::Service, [f32], WeightsHeader>;
pub type WeightsSubscriber = Subscriber<ipc::Service, [f32], WeightsHeader>;

/// An iceoryx2 call that failed: what it was for, and iceoryx2's error.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {reason}")]
pub struct TransportError {
    pub what: &'static str,
    pub reason: String,
}

fn err(what: &'static str, e: impl std::fmt::Debug) -> TransportError {
    TransportError { what, reason: format!("{e:?}") }
}

/// Longest a process waits for one transport set-up (its node, services and ports) before it
/// gives up with an error naming the step and the domain's files.
pub const SETUP_TIMEOUT: Duration = Duration::from_secs(20);

/// This user's iceoryx2 domain: the prefix of its /dev/shm files and its private directory.
#[derive(Debug)]
pub struct Domain {
    pub prefix: String,
    pub dir: PathBuf,
    config: Config,
}

const SHM_DIR: &str = "/dev/shm";
/// How iceoryx2's global management file's name ends (`global.node.global-mgmt-suffix`).
const GLOBAL_MGMT_SUFFIX: &str = ".global_mgmt";

fn uid() -> u32 {
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() }
}

/// The domain of this process (made and checked once).
pub fn domain() -> Result<&'static Domain, TransportError> {
    static DOMAIN: OnceLock<Result<Domain, TransportError>> = OnceLock::new();
    DOMAIN.get_or_init(make_domain).as_ref().map_err(|e| TransportError { what: e.what, reason: e.reason.clone() })
}

fn make_domain() -> Result<Domain, TransportError> {
    let name = std::env::var("CLAD_IPC_DOMAIN").unwrap_or_else(|_| format!("clad{}", uid()));
    if name.is_empty() || !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
        return Err(TransportError {
            what: "domain",
            reason: format!("CLAD_IPC_DOMAIN {name:?}: only letters, digits and '-'"),
        });
    }
    let prefix = format!("{name}_");
    let dir = std::env::temp_dir().join(format!("{name}.iceoryx2"));
    private_dir(&dir)?;
    let mut config = Config::default();
    config.global.prefix = prefix.as_str().try_into().map_err(|e| err("domain prefix", e))?;
    let root = dir
        .to_str()
        .ok_or_else(|| TransportError { what: "domain", reason: format!("{} is not UTF-8", dir.display()) })?;
    config.global.set_root_path(&root.try_into().map_err(|e| err("domain directory", e))?);
    Ok(Domain { prefix, dir, config })
}

/// Creates `dir` mode 0700, or checks that the existing one is a directory of ours that nobody
/// else can write (a neighbour's could hold or swap our node files).
fn private_dir(dir: &StdPath) -> Result<(), TransportError> {
    let fail = |reason: String| TransportError { what: "domain directory", reason };
    match std::fs::create_dir(dir) {
        Ok(()) => std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| fail(format!("{}: {e}", dir.display())))?,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(fail(format!("{}: {e}", dir.display()))),
    }
    let m = std::fs::symlink_metadata(dir).map_err(|e| fail(format!("{}: {e}", dir.display())))?;
    if !m.is_dir() || m.uid() != uid() || m.mode() & 0o022 != 0 {
        return Err(fail(format!(
            "{}: {}, owned by uid {}, mode {:o}; it must be a directory of uid {} that only it can write: remove it, or set TMPDIR or CLAD_IPC_DOMAIN",
            dir.display(),
            if m.is_dir() { "a directory" } else { "not a directory" },
            m.uid(),
            m.mode() & 0o7777,
            uid()
        )));
    }
    Ok(())
}

impl Domain {
    /// Refuses a file of the domain in /dev/shm that another user owns (made before ours to
    /// control it) and makes ours readable by us only: iceoryx2 creates its global management
    /// file for every user (mode 0666), so a neighbour could truncate it under a running job.
    fn guard_shared_memory(&self) -> Result<(), TransportError> {
        let Ok(entries) = std::fs::read_dir(SHM_DIR) else { return Ok(()) };
        for entry in entries.flatten() {
            let name = entry.file_name();
            if !name.to_string_lossy().starts_with(&self.prefix) {
                continue;
            }
            let Ok(m) = entry.metadata() else { continue };
            if m.uid() != uid() {
                return Err(TransportError {
                    what: "shared memory",
                    reason: format!(
                        "{SHM_DIR}/{} belongs to uid {}, not to uid {}: another user made it; remove it (its owner or root), or set CLAD_IPC_DOMAIN",
                        name.to_string_lossy(),
                        m.uid(),
                        uid()
                    ),
                });
            }
            // A readable, empty management file is damaged (iceoryx2 sizes it before it makes it
            // readable) and would make every node wait on it: make it anew.
            if name.to_string_lossy().ends_with(GLOBAL_MGMT_SUFFIX) && m.len() == 0 && m.mode() & 0o400 != 0 {
                crate::say!("iceoryx2: {SHM_DIR}/{} was empty (damaged); removed it", name.to_string_lossy());
                let _ = std::fs::remove_file(entry.path());
                continue;
            }
            if m.mode() & 0o077 != 0 {
                let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
            }
        }
        Ok(())
    }
}

/// Runs one set-up step; if it has not returned after `SETUP_TIMEOUT` (an iceoryx2 wait that
/// cannot be interrupted), the process ends with exit code 1 and a line naming the step.
fn bounded<T>(what: &'static str, step: impl FnOnce() -> Result<T, TransportError>) -> Result<T, TransportError> {
    let (done, wait) = std::sync::mpsc::channel::<()>();
    let dir = domain().map(|d| format!("{} and {SHM_DIR}/{}*", d.dir.display(), d.prefix)).unwrap_or_default();
    std::thread::spawn(move || {
        if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = wait.recv_timeout(SETUP_TIMEOUT) {
            crate::say!(
                "error: iceoryx2: {what} did not finish in {} s; its files are {dir} (a damaged or foreign file there blocks it: remove them when no run is going)",
                SETUP_TIMEOUT.as_secs()
            );
            std::process::exit(1);
        }
    });
    let out = step();
    drop(done);
    out
}

/// A node that reacts to SIGINT/SIGTERM through `Node::wait` (the process then shuts down cleanly).
pub fn node() -> Result<Node<ipc::Service>, TransportError> {
    quiet();
    let domain = domain()?;
    domain.guard_shared_memory()?;
    let node = NodeBuilder::new()
        .config(&domain.config)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| err("node", e))?;
    domain.guard_shared_memory()?;
    Ok(node)
}

/// SIGINT and SIGTERM, which stop a run. The launcher starts its learner and actors with them
/// blocked (`hold_stop_signals`); each lets them through once its ports are open
/// (`catch_stop_signals`). Before that, a stop would kill the process by the default action
/// (iceoryx2 installs its handler lazily, on the first `Node::wait`), or, once handled, make a
/// set-up step that was waiting fail with `Interrupt`; either way a stage stopped in its first
/// moments was reported as failed. Held back, the stop is seen by the first `wait` instead.
pub const STOP_SIGNALS: [i32; 2] = [libc::SIGINT, libc::SIGTERM];

fn stop_signal_set() -> libc::sigset_t {
    // SAFETY: sigemptyset/sigaddset on a local set (async-signal-safe).
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in STOP_SIGNALS {
            libc::sigaddset(&mut set, s);
        }
        set
    }
}

/// To be called in a child process between fork and exec: blocks `STOP_SIGNALS` (the signal mask
/// survives exec). Only async-signal-safe calls.
pub fn hold_stop_signals() -> std::io::Result<()> {
    let set = stop_signal_set();
    // SAFETY: sigprocmask(2) on this single-threaded, freshly forked process.
    if unsafe { libc::sigprocmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Installs iceoryx2's SIGINT/SIGTERM handler, then unblocks what `hold_stop_signals` held: a
/// stop that already arrived is recorded and seen by the next `Node::wait`.
fn catch_stop_signals() {
    // Touches iceoryx2's handler singleton (which registers its handlers) and consumes nothing:
    // no signal can have been recorded before the handler existed.
    let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
    let set = stop_signal_set();
    // SAFETY: pthread_sigmask(3) on the calling thread; it only lets pending signals through.
    unsafe {
        libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
    }
}

/// iceoryx2 warns that it runs on its built-in defaults (no config file): that is intended.
fn quiet() {
    set_log_level(LogLevel::Error);
}

/// Removes what killed processes left in shared memory, so it never blocks a new run.
pub fn remove_stale_resources() {
    quiet();
    let Ok(domain) = domain() else { return };
    let _ = Node::<ipc::Service>::list(&domain.config, |state| {
        if let NodeState::<ipc::Service>::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}

/// One transitions service per actor id, so the learner can take from each in turn (a single
/// subscriber drains its first publisher's queue first and starves the others).
fn transitions_service(
    node: &Node<ipc::Service>,
    ns: &str,
    actor_id: u32,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Transition, ()>, TransportError>
{
    let name = service_name(ns, &format!("transitions/{actor_id}"));
    node.service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<Transition>()
        .enable_safe_overflow(false)
        .history_size(0)
        .subscriber_max_buffer_size(TRANSITION_QUEUE)
        .max_subscribers(1)
        // A killed actor's publisher lingers until its stale resources are removed.
        .max_publishers(4)
        .max_nodes(6)
        .open_or_create()
        .map_err(|e| err("transitions service", e))
}

fn weights_service(
    node: &Node<ipc::Service>,
    ns: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [f32], WeightsHeader>,
    TransportError,
> {
    let name = service_name(ns, "weights");
    node.service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsHeader>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .max_publishers(1)
        .max_subscribers(2 * MAX_ACTORS)
        .max_nodes(2 * MAX_ACTORS + 2)
        .open_or_create()
        .map_err(|e| err("weights service", e))
}

pub struct LearnerPorts {
    pub node: Node<ipc::Service>,
    transitions: Vec<TransitionSubscriber>,
    next: usize,
    pub weights: WeightsPublisher,
}

impl LearnerPorts {
    pub fn open(ns: &str, num_weights: usize, actors: u32) -> Result<Self, TransportError> {
        let ports = bounded("the learner's set-up", || Self::open_now(ns, num_weights, actors))?;
        catch_stop_signals();
        Ok(ports)
    }

    fn open_now(ns: &str, num_weights: usize, actors: u32) -> Result<Self, TransportError> {
        let node = node()?;
        let transitions = (0..actors)
            .map(|a| {
                transitions_service(&node, ns, a)?
                    .subscriber_builder()
                    .buffer_size(TRANSITION_QUEUE)
                    .create()
                    .map_err(|e| err("transitions subscriber", e))
            })
            .collect::<Result<Vec<_>, TransportError>>()?;
        let weights = weights_service(&node, ns)?
            .publisher_builder()
            .initial_max_slice_len(num_weights)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| err("weights publisher", e))?;
        Ok(LearnerPorts { node, transitions, next: 0, weights })
    }

    /// The next waiting transition, taking from the actors in turn.
    pub fn receive(&mut self) -> Result<Option<Transition>, TransportError> {
        let n = self.transitions.len();
        for k in 0..n {
            let i = (self.next + k) % n;
            if let Some(sample) = self.transitions[i].receive().map_err(|e| err("receive transition", e))? {
                self.next = (i + 1) % n;
                return Ok(Some(*sample.payload()));
            }
        }
        Ok(None)
    }

    /// Publishes the policy parameters as version `version`.
    pub fn publish_weights(&self, params: &[f32], version: u64) -> Result<(), TransportError> {
        let mut sample = self.weights.loan_slice_uninit(params.len()).map_err(|e| err("loan weights", e))?;
        sample.user_header_mut().version = version;
        let sample = sample.write_from_slice(params);
        sample.send().map_err(|e| err("send weights", e))?;
        Ok(())
    }

    /// Delivers the weights history to subscribers that joined since the last call.
    pub fn update_connections(&self) {
        let _ = self.weights.update_connections();
    }

    /// False once SIGINT/SIGTERM arrived.
    pub fn wait(&self, d: Duration) -> bool {
        self.node.wait(d).is_ok()
    }
}

pub struct ActorPorts {
    pub node: Node<ipc::Service>,
    pub transitions: TransitionPublisher,
    pub weights: WeightsSubscriber,
}

impl ActorPorts {
    pub fn open(ns: &str, actor_id: u32) -> Result<Self, TransportError> {
        let ports = bounded("the actor's set-up", || Self::open_now(ns, actor_id))?;
        catch_stop_signals();
        Ok(ports)
    }

    fn open_now(ns: &str, actor_id: u32) -> Result<Self, TransportError> {
        let node = node()?;
        let transitions = transitions_service(&node, ns, actor_id)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| err("transitions publisher", e))?;
        let weights = weights_service(&node, ns)?
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| err("weights subscriber", e))?;
        Ok(ActorPorts { node, transitions, weights })
    }

    /// Sends one transition, waiting while the learner's queue for this actor is full.
    pub fn send(&self, t: &Transition) -> Result<(), TransportError> {
        let sample = self.transitions.loan_uninit().map_err(|e| err("loan transition", e))?;
        sample.write_payload(*t).send().map_err(|e| err("send transition", e))?;
        Ok(())
    }

    /// Copies the newest weights, if any arrived, into `params`; returns their version.
    pub fn newest_weights(&self, params: &mut Vec<f32>) -> Result<Option<u64>, TransportError> {
        let mut version = None;
        while let Some(sample) = self.weights.receive().map_err(|e| err("receive weights", e))? {
            params.clear();
            params.extend_from_slice(sample.payload());
            version = Some(sample.user_header().version);
        }
        Ok(version)
    }
}
