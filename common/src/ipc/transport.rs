//! The iceoryx2 services of one run (names and payloads in `wire`), opened the same way by the
//! learner and the actors.
//!
//! - transitions (one service per actor): no safe overflow; publishers retry until delivered, so a full learner queue
//!   makes the actor wait (this is the rate limit: the learner takes a transition only when its
//!   updates have caught up) and nothing is ever overwritten. Each publisher pre-allocates
//!   subscribers × `TRANSITION_QUEUE` chunks.
//! - states (one per actor, to the learner) and resume points (one per actor, from it): an actor
//!   loop's state as JSON bytes; resume has history 1, so a (re)started actor gets the newest.
//! - weights: one `[f32]` slice with a `WeightsHeader`; every version an actor may still act with
//!   stays in its buffer and in the history a late subscriber gets (`Schedule::versions_kept`).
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

use crate::ipc::policy_lag::{MAX_VERSIONS_KEPT, Schedule};
use crate::ipc::wire::{ActorStateHeader, SentTransition, WeightsHeader, service_name};

/// Transitions an actor may have in flight before it waits for the learner.
pub const TRANSITION_QUEUE: usize = 64;

pub type TransitionPublisher = Publisher<ipc::Service, SentTransition, ()>;
pub type TransitionSubscriber = Subscriber<ipc::Service, SentTransition, ()>;
pub type WeightsPublisher = Publisher<ipc::Service, [f32], WeightsHeader>;
pub type WeightsSubscriber = Subscriber<ipc::Service, [f32], WeightsHeader>;

/// An iceoryx2 call that failed: what it was for, and iceoryx2's error.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {reason}")]
pub struct TransportError {
    what: &'static str,
    reason: String,
}

/// The exit status of an actor that cannot run for want of room in /dev/shm: the launcher does
/// not restart it (it would fail again) but stops the run with its reason.
pub const EXIT_NO_SHARED_MEMORY: u8 = 75;

impl TransportError {
    /// Whether this is `check_room`'s refusal (not a failure a restart could mend).
    pub fn is_no_room(&self) -> bool {
        self.what == "/dev/shm"
    }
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
    prefix: String,
    dir: PathBuf,
    config: Config,
}

const SHM_DIR: &str = "/dev/shm";
/// How iceoryx2's global management file's name ends (`global.node.global-mgmt-suffix`).
const GLOBAL_MGMT_SUFFIX: &str = ".global_mgmt";

/// Refuses to go on when /dev/shm cannot hold the domain's shared memory: iceoryx2 sizes its
/// segments (sparse files) when it creates them, and a page that tmpfs cannot back is a SIGBUS
/// when first written, not an error. So the bytes the domain's files may still take (their sizes
/// less what tmpfs holds of them) must fit in what /dev/shm has free.
fn check_room() -> Result<(), TransportError> {
    use std::os::unix::fs::MetadataExt;
    let prefix = &domain()?.prefix;
    let mut need = 0u64;
    let files = std::fs::read_dir(SHM_DIR).map_err(|e| err("/dev/shm", e))?;
    for entry in files.flatten() {
        if entry.file_name().to_string_lossy().starts_with(prefix.as_str())
            && let Ok(m) = entry.metadata()
        {
            need += m.size().saturating_sub(m.blocks() * 512);
        }
    }
    room_for(need)
}

/// Before the ports are made (iceoryx2 writes parts of its segments as it makes them): room for
/// the payloads alone, a floor of what the segments take. `check_room` checks the whole after.
fn room_for_payloads(weights_bytes: usize, schedule: &Schedule) -> Result<(), TransportError> {
    let kept = versions_kept(schedule)?;
    let transitions = schedule.actors as usize * TRANSITION_QUEUE * std::mem::size_of::<SentTransition>();
    room_for(weights_bytes.saturating_mul(kept).saturating_add(transitions) as u64)
}

fn room_for(need: u64) -> Result<(), TransportError> {
    let free = free_bytes(SHM_DIR).map_err(|e| err("/dev/shm", e))?;
    if need > free {
        let mb = |b: u64| b as f64 / (1 << 20) as f64;
        let reason = format!(
            "{:.2} MB free, the shared memory of this run (policy weights, transition queues) needs {:.2} MB more; make /dev/shm larger or run --inline",
            mb(free),
            mb(need)
        );
        return Err(TransportError { what: "/dev/shm", reason });
    }
    Ok(())
}

/// The bytes an unprivileged writer may still put on the file system holding `dir`.
fn free_bytes(dir: &str) -> std::io::Result<u64> {
    let path = std::ffi::CString::new(dir).expect("no NUL in a constant path");
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a NUL-terminated path and a statvfs the call fills in.
    if unsafe { libc::statvfs(path.as_ptr(), &mut s) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(s.f_bavail as u64 * s.f_frsize as u64)
}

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

type PortFactory<T, H> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, H>;

/// The versions of the policy actors can still find (`Schedule::versions_kept`), checked against
/// `policy_lag::MAX_VERSIONS_KEPT` before anything is mapped.
fn versions_kept(schedule: &Schedule) -> Result<usize, TransportError> {
    let kept = schedule.versions_kept();
    if kept > MAX_VERSIONS_KEPT {
        return Err(TransportError {
            what: "weights service",
            reason: format!(
                "train.policy_lag {} with train.weights_every {} and {} actors of {} envs keeps {kept} policy versions in shared memory, more than {MAX_VERSIONS_KEPT}: raise train.weights_every",
                schedule.lag, schedule.every, schedule.actors, schedule.envs
            ),
        });
    }
    Ok(kept)
}

/// States an actor may have sent ahead: one before each batch, and its batches wait on the
/// transitions queue.
fn states_queue(schedule: &Schedule) -> usize {
    TRANSITION_QUEUE / schedule.envs as usize + 4
}

/// One transitions service per actor id, so the learner can take from each in turn (a single
/// subscriber drains its first publisher's queue first and starves the others).
fn transitions_service(
    node: &Node<ipc::Service>,
    ns: &str,
    actor_id: u32,
) -> Result<PortFactory<SentTransition, ()>, TransportError> {
    let name = service_name(ns, &format!("transitions/{actor_id}"));
    node.service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<SentTransition>()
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

/// An actor's states (`states/<id>`, to the learner) or its resume point (`resume/<id>`, from it).
fn state_service(
    node: &Node<ipc::Service>,
    ns: &str,
    what: &str,
    actor_id: u32,
    schedule: &Schedule,
) -> Result<PortFactory<[u8], ActorStateHeader>, TransportError> {
    let name = service_name(ns, &format!("{what}/{actor_id}"));
    let resume = what == "resume";
    let builder = node
        .service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<[u8]>()
        .user_header::<ActorStateHeader>()
        .enable_safe_overflow(resume)
        .history_size(if resume { 1 } else { 0 })
        .subscriber_max_buffer_size(if resume { 1 } else { states_queue(schedule) })
        .max_publishers(4)
        .max_subscribers(4)
        .max_nodes(6);
    builder.open_or_create().map_err(|e| err("actor state service", e))
}

fn weights_service(
    node: &Node<ipc::Service>,
    ns: &str,
    schedule: &Schedule,
) -> Result<PortFactory<[f32], WeightsHeader>, TransportError> {
    let name = service_name(ns, "weights");
    let kept = versions_kept(schedule)?;
    let subscribers = 2 * schedule.actors as usize + 2;
    node.service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsHeader>()
        .enable_safe_overflow(true)
        .history_size(kept)
        .subscriber_max_buffer_size(kept)
        .max_publishers(1)
        .max_subscribers(subscribers)
        .max_nodes(subscribers + 2)
        .open_or_create()
        .map_err(|e| err("weights service", e))
}

type StatePublisher = Publisher<ipc::Service, [u8], ActorStateHeader>;
type StateSubscriber = Subscriber<ipc::Service, [u8], ActorStateHeader>;

fn state_publisher(factory: &PortFactory<[u8], ActorStateHeader>) -> Result<StatePublisher, TransportError> {
    factory
        .publisher_builder()
        .initial_max_slice_len(STATE_BYTES)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| err("actor state publisher", e))
}

/// Room first mapped for one actor state (it grows when a state is larger).
const STATE_BYTES: usize = 16 << 10;

fn send_state(publisher: &StatePublisher, header: ActorStateHeader, bytes: &[u8]) -> Result<(), TransportError> {
    let mut sample = publisher.loan_slice_uninit(bytes.len()).map_err(|e| err("loan actor state", e))?;
    *sample.user_header_mut() = header;
    sample.write_from_slice(bytes).send().map_err(|e| err("send actor state", e))?;
    Ok(())
}

fn receive_state(subscriber: &StateSubscriber) -> Result<Option<(ActorStateHeader, Vec<u8>)>, TransportError> {
    let Some(sample) = subscriber.receive().map_err(|e| err("receive actor state", e))? else { return Ok(None) };
    Ok(Some((*sample.user_header(), sample.payload().to_vec())))
}

pub struct LearnerPorts {
    node: Node<ipc::Service>,
    transitions: Vec<TransitionSubscriber>,
    states: Vec<StateSubscriber>,
    resume: Vec<StatePublisher>,
    weights: WeightsPublisher,
}

impl LearnerPorts {
    pub fn open(ns: &str, num_weights: usize, schedule: &Schedule) -> Result<Self, TransportError> {
        let ports = bounded("the learner's set-up", || Self::open_now(ns, num_weights, schedule))?;
        catch_stop_signals();
        Ok(ports)
    }

    fn open_now(ns: &str, num_weights: usize, schedule: &Schedule) -> Result<Self, TransportError> {
        room_for_payloads(num_weights * 4, schedule)?;
        let node = node()?;
        let weights = weights_service(&node, ns, schedule)?
            .publisher_builder()
            .initial_max_slice_len(num_weights)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| err("weights publisher", e))?;
        let (mut transitions, mut states, mut resume) = (Vec::new(), Vec::new(), Vec::new());
        for a in 0..schedule.actors as u32 {
            transitions.push(
                transitions_service(&node, ns, a)?
                    .subscriber_builder()
                    .buffer_size(TRANSITION_QUEUE)
                    .create()
                    .map_err(|e| err("transitions subscriber", e))?,
            );
            states.push(
                state_service(&node, ns, "states", a, schedule)?
                    .subscriber_builder()
                    .buffer_size(states_queue(schedule))
                    .create()
                    .map_err(|e| err("actor state subscriber", e))?,
            );
            resume.push(state_publisher(&state_service(&node, ns, "resume", a, schedule)?)?);
        }
        check_room()?;
        Ok(LearnerPorts { node, transitions, states, resume, weights })
    }

    /// The next transition waiting from `actor`, if any.
    pub fn receive(&self, actor: u32) -> Result<Option<SentTransition>, TransportError> {
        let sample = self.transitions[actor as usize].receive().map_err(|e| err("receive transition", e))?;
        Ok(sample.map(|s| *s.payload()))
    }

    /// The next state waiting from `actor`, if any.
    pub fn receive_state(&self, actor: u32) -> Result<Option<(ActorStateHeader, Vec<u8>)>, TransportError> {
        receive_state(&self.states[actor as usize])
    }

    /// Tells `actor` (and any later incarnation of it) where to continue.
    pub fn publish_resume(&self, actor: u32, header: ActorStateHeader, state: &[u8]) -> Result<(), TransportError> {
        send_state(&self.resume[actor as usize], header, state)
    }

    /// Publishes the policy parameters after `taken` transitions and `version` updates.
    pub fn publish_weights(&self, params: &[f32], version: u64, taken: u64) -> Result<(), TransportError> {
        let mut sample = self.weights.loan_slice_uninit(params.len()).map_err(|e| err("loan weights", e))?;
        *sample.user_header_mut() = WeightsHeader { version, taken };
        let sample = sample.write_from_slice(params);
        sample.send().map_err(|e| err("send weights", e))?;
        Ok(())
    }

    /// Delivers the weights history and the resume points to subscribers that joined since the
    /// last call.
    pub fn update_connections(&self) {
        let _ = self.weights.update_connections();
        for r in &self.resume {
            let _ = r.update_connections();
        }
    }

    /// False once SIGINT/SIGTERM arrived.
    pub fn wait(&self, d: Duration) -> bool {
        self.node.wait(d).is_ok()
    }
}

pub struct ActorPorts {
    pub node: Node<ipc::Service>,
    transitions: TransitionPublisher,
    states: StatePublisher,
    resume: StateSubscriber,
    weights: WeightsSubscriber,
}

impl ActorPorts {
    pub fn open(ns: &str, actor_id: u32, schedule: &Schedule) -> Result<Self, TransportError> {
        let ports = bounded("the actor's set-up", || Self::open_now(ns, actor_id, schedule))?;
        catch_stop_signals();
        Ok(ports)
    }

    fn open_now(ns: &str, actor_id: u32, schedule: &Schedule) -> Result<Self, TransportError> {
        let node = node()?;
        let transitions = transitions_service(&node, ns, actor_id)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| err("transitions publisher", e))?;
        let states = state_publisher(&state_service(&node, ns, "states", actor_id, schedule)?)?;
        let resume = state_service(&node, ns, "resume", actor_id, schedule)?
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| err("resume subscriber", e))?;
        let weights = weights_service(&node, ns, schedule)?
            .subscriber_builder()
            .buffer_size(versions_kept(schedule)?)
            .create()
            .map_err(|e| err("weights subscriber", e))?;
        check_room()?;
        Ok(ActorPorts { node, transitions, states, resume, weights })
    }

    /// Sends one transition, waiting while the learner's queue for this actor is full.
    pub fn send(&self, t: &SentTransition) -> Result<(), TransportError> {
        let sample = self.transitions.loan_uninit().map_err(|e| err("loan transition", e))?;
        sample.write_payload(*t).send().map_err(|e| err("send transition", e))?;
        Ok(())
    }

    /// Sends the actor loop's state before batch `local_batch`.
    pub fn send_state(&self, local_batch: u64, state: &[u8]) -> Result<(), TransportError> {
        send_state(&self.states, ActorStateHeader { local_batch, fresh: 0 }, state)
    }

    /// The newest resume point the learner published since the last call, if any.
    pub fn resume(&self) -> Result<Option<(ActorStateHeader, Vec<u8>)>, TransportError> {
        let mut newest = None;
        while let Some(r) = receive_state(&self.resume)? {
            newest = Some(r);
        }
        Ok(newest)
    }

    /// Calls `take` with each policy version that arrived since the last call, oldest first.
    pub fn weights(&self, mut take: impl FnMut(WeightsHeader, &[f32])) -> Result<(), TransportError> {
        while let Some(sample) = self.weights.receive().map_err(|e| err("receive weights", e))? {
            take(*sample.user_header(), sample.payload());
        }
        Ok(())
    }
}
