//! The distributed `launcher run`: starts the learner and N actor processes under a per-run
//! iceoryx2 namespace, shows progress from the learner's per-epoch lines, restarts dead actors
//! (with backoff, up to a limit) and a learner killed by a signal (from its last checkpoint, with
//! new actors), forwards Ctrl-C/SIGTERM to the learner so it finishes cleanly, and exits non-zero
//! if the learner fails or no actor is left. Every child gets SIGTERM when the launcher dies (even
//! by SIGKILL), so none outlives it; the learner keeps the run directory's lock until it is gone.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use common::files::write_atomic;
use serde_json::Value;

/// Restarts of one actor id before the launcher gives up on it.
pub const MAX_RESTARTS: u32 = 5;

fn sibling_binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the launcher binary")?;
    let path = exe.with_file_name(name);
    if !path.exists() {
        bail!("{} not found: build every binary with `cargo build --release --bins`", path.display());
    }
    Ok(path)
}

/// A supervised process's restarts: each exit is followed by a restart after a doubling backoff
/// (0.2 s, 0.4 s, ...), up to `MAX_RESTARTS`; then it is given up.
#[derive(Default)]
struct Restarts {
    done: u32,
    at: Option<Instant>,
}

impl Restarts {
    /// After an exit: the backoff before the restart now scheduled, or none when the restarts are
    /// used up.
    fn schedule(&mut self) -> Option<Duration> {
        if self.done >= MAX_RESTARTS {
            return None;
        }
        let backoff = Duration::from_millis(200 << self.done);
        self.at = Some(Instant::now() + backoff);
        Some(backoff)
    }

    /// Whether the scheduled restart is due; then it is counted.
    fn due(&mut self) -> bool {
        if self.at.is_none_or(|t| Instant::now() < t) {
            return false;
        }
        (self.at, self.done) = (None, self.done + 1);
        true
    }

    /// No more restarts: a restart would fail the same way.
    fn use_up(&mut self) {
        (self.at, self.done) = (None, MAX_RESTARTS);
    }
}

/// The run's error when `who` used up its restarts: its own last error line and its log.
fn gave_up(who: &str, log: &Path) -> String {
    let last = last_error(log).map_or(String::new(), |e| format!(", its last error: {e}"));
    format!(
        "{who} failed {MAX_RESTARTS} restarts{last}; the learner stopped with its checkpoint (log: {})",
        log.display()
    )
}

struct ActorSlot {
    child: Option<Child>,
    /// It exited with success: the run needs nothing more of it.
    finished: bool,
    restarts: Restarts,
    /// Transitions the learner had from this actor at the last epoch line, and since when.
    sent: u64,
    progress_at: Instant,
    /// The actor process's CPU time (clock ticks) when last looked at, and when it last moved.
    cpu: u64,
    cpu_moved_at: Instant,
}

impl ActorSlot {
    fn new(child: Child) -> Self {
        let now = Instant::now();
        let mut slot = ActorSlot {
            child: None,
            finished: false,
            restarts: Restarts::default(),
            sent: 0,
            progress_at: now,
            cpu: 0,
            cpu_moved_at: now,
        };
        slot.started(child);
        slot
    }

    /// A new actor process in this slot: its stall and CPU clocks start now.
    fn started(&mut self, child: Child) {
        let now = Instant::now();
        (self.child, self.progress_at, self.cpu, self.cpu_moved_at) = (Some(child), now, 0, now);
        self.finished = false;
    }
}

/// A running actor whose transitions do not arrive but which uses CPU (starved on a loaded
/// machine, or its learner slow to write epoch lines) is killed only after this many stall times.
const BUSY_STALLS: u32 = 5;

/// The process state letter of `pid` (R, S, T for stopped, ...) and its CPU time (user + system,
/// clock ticks), from /proc/PID/stat: fields 3, 14 and 15, counted after the command's ")".
fn process_stat(pid: u32) -> Option<(char, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields: Vec<&str> = stat.rsplit_once(") ")?.1.split(' ').collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<u64>().ok());
    Some((fields.first()?.chars().next()?, ticks(11)? + ticks(12)?))
}

/// Whether an actor silent for `silent` whose CPU time last moved `cpu_still` ago is stalled, and
/// for how long it is said to have sent nothing: `stall` with no CPU used for as long, or
/// `BUSY_STALLS` × `stall` whatever its CPU.
fn stalled(silent: Duration, cpu_still: Duration, stall: Duration) -> Option<String> {
    if silent > stall && cpu_still > stall {
        Some(format!("{:.0} s", stall.as_secs_f64()))
    } else if silent > stall * BUSY_STALLS {
        Some(format!("{:.0} s while using CPU", (stall * BUSY_STALLS).as_secs_f64()))
    } else {
        None
    }
}

fn process_state(pid: u32) -> Option<char> {
    process_stat(pid).map(|(state, _)| state)
}

/// `cmd`'s process gets SIGTERM when the launcher dies: the learner then finishes cleanly (final
/// checkpoint, summary marked interrupted) and actors release their shared memory.
pub fn die_with_launcher(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: prctl(2) in the child before exec; it only sets the child's own death signal.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        })
    }
}

/// A learner or actor process: dies with the launcher, and starts with SIGINT/SIGTERM held until
/// its ports are open (`common::ipc::transport::STOP_SIGNALS`), so a stop in its first moments ends
/// it cleanly too instead of killing it or failing its set-up.
fn run_process(bin: &Path) -> Command {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(bin);
    die_with_launcher(&mut cmd);
    // SAFETY: sigprocmask(2) in the child before exec (std has reset its mask by then).
    unsafe {
        cmd.pre_exec(common::ipc::transport::hold_stop_signals);
    }
    cmd
}

/// `generation` counts the run's resumes (its MCAP files before this one), `incarnation` this
/// actor id's restarts: together they keep episode ids and seeds unique over the whole run.
fn spawn_actor(
    bin: &Path,
    dir: &Path,
    ns: &str,
    (id, actors): (u32, u32),
    generation: u32,
    incarnation: u32,
) -> Result<Child> {
    let log = common::files::append(&dir.join(format!("actor{id}.log")))?;
    run_process(bin)
        .args(["--run-dir", &dir.display().to_string(), "--namespace", ns])
        .args(["--actor-id", &id.to_string(), "--incarnation", &incarnation.to_string()])
        .args(["--generation", &generation.to_string(), "--actors", &actors.to_string()])
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .with_context(|| format!("cannot start {}", bin.display()))
}

/// The evaluator process (`learner --evaluate`): validates the learner's epoch-end snapshots.
fn spawn_evaluator(bin: &Path, dir: &Path) -> Result<Child> {
    let log = common::files::append(&dir.join("evaluator.log"))?;
    // Not `run_process`: it holds nothing a signal could cut (its results are written atomically),
    // so SIGTERM's default action, also as the launcher's death signal, ends it.
    let mut cmd = Command::new(bin);
    die_with_launcher(&mut cmd)
        .args(["--evaluate", "--run-dir", &dir.display().to_string()])
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .with_context(|| format!("cannot start {} --evaluate", bin.display()))
}

/// The evaluator and what the launcher decided about it: restarted like an actor when it dies,
/// killed (and so restarted) when a validation waits on it but its CPU time stands still for the
/// stall time (stopped, hung). Its work is in files, so a restart redoes what was cut.
struct EvaluatorSlot {
    child: Option<Child>,
    restarts: Restarts,
    cpu: u64,
    cpu_moved_at: Instant,
}

/// The learner inherits the run directory's lock, so the directory stays locked until the
/// learner is gone too, even if the launcher is killed first.
fn keep_lock(cmd: &mut Command, fd: i32) {
    use std::os::unix::process::CommandExt;
    // SAFETY: fcntl(2) in the child before exec, on a descriptor the parent holds open.
    unsafe {
        cmd.pre_exec(move || {
            libc::fcntl(fd, libc::F_SETFD, 0);
            Ok(())
        });
    }
}

fn terminate(child: &Child) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
}

/// A learner process and the lines of its stdout.
struct LearnerProcess {
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
    /// Its iceoryx2 namespace (a fresh one per learner incarnation).
    namespace: String,
}

/// Starts the learner of `dir` (it resumes from the newest checkpoint if there is one).
fn spawn_learner(bin: &Path, dir: &Path, actors: u32, lock: &learner::run_dir::RunLock) -> Result<LearnerProcess> {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let namespace = format!("{}-{nanos}", std::process::id());
    let mut cmd = run_process(bin);
    keep_lock(&mut cmd, lock.fd());
    let mut child = cmd
        .args(["--run-dir", &dir.display().to_string(), "--namespace", &namespace, "--actors", &actors.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("cannot start {}", bin.display()))?;
    let (tx, lines) = std::sync::mpsc::channel::<String>();
    let out = child.stdout.take().expect("piped stdout");
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(out).lines().map_while(|l| l.ok()) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Ok(LearnerProcess { child, lines, namespace })
}

/// Restarts of the learner (killed by a signal) before the launcher gives up.
pub const MAX_LEARNER_RESTARTS: u32 = 3;

/// Runs the learner and `actors` actor processes in `dir` (claimed, locked by `lock`); returns
/// the learner's exit status. A learner killed by a signal is restarted from its last checkpoint
/// (with new actors: the run's generation changes), up to `MAX_LEARNER_RESTARTS` times.
/// `progress` gets each epoch's metrics.
pub fn run(
    dir: &Path,
    actors: u32,
    lock: &learner::run_dir::RunLock,
    progress: &mut dyn FnMut(&serde_json::Map<String, Value>),
) -> Result<ExitStatus> {
    let mut s = Supervisor::start(dir, actors, lock)?;
    let status = loop {
        s.take_lines(progress);
        s.watch_learner_stopped();
        s.kill_stalled_actors();
        match s.learner_exit()? {
            LearnerExit::Running => {}
            LearnerExit::Restarted => continue,
            LearnerExit::Ended(status) => break status,
        }
        s.forward_stop();
        s.tend_actors()?;
        s.tend_evaluator()?;
        s.stop_without_actors();
        std::thread::sleep(Duration::from_millis(20));
    };
    s.finish(status, progress)
}

/// What the learner process did since the last look.
enum LearnerExit {
    Running,
    /// Killed by a signal and started again from its checkpoint, with new actors.
    Restarted,
    /// Exited (or killed past the restart limit): the run is over.
    Ended(ExitStatus),
}

/// The processes of one distributed run and what the launcher has decided about them.
struct Supervisor<'a> {
    dir: &'a Path,
    actors: u32,
    lock: &'a learner::run_dir::RunLock,
    learner_bin: PathBuf,
    actor_bin: PathBuf,
    stop: &'static std::sync::atomic::AtomicBool,
    /// The run's resumes so far (its MCAP files before the current learner's).
    generation: u32,
    learner: LearnerProcess,
    learner_restarts: u32,
    slots: Vec<ActorSlot>,
    actor_restarts: u64,
    /// An actor sending nothing for this long is killed (and restarted).
    stall: Duration,
    /// The learner has been sent SIGTERM (Ctrl-C forwarded, or no actor left).
    stop_sent: bool,
    no_actor_left: bool,
    /// Why an actor cannot run on this machine at all (no room in /dev/shm): the run's error.
    actor_cannot_run: Option<String>,
    /// The first actor past its restart limit, with its last error line.
    actor_gave_up: Option<String>,
    learner_stopped_said: bool,
    learner_gave_up: Option<String>,
    evaluator: EvaluatorSlot,
}

impl<'a> Supervisor<'a> {
    fn start(dir: &'a Path, actors: u32, lock: &'a learner::run_dir::RunLock) -> Result<Self> {
        let (learner_bin, actor_bin) = (sibling_binary("learner")?, sibling_binary("actor")?);
        common::ipc::transport::remove_stale_resources();
        let stop = crate::stop::flag()?;
        let generation = common::logs::mcap_log::log_files(dir).len() as u32;
        let learner = spawn_learner(&learner_bin, dir, actors, lock)?;
        let evaluator = EvaluatorSlot {
            child: Some(spawn_evaluator(&learner_bin, dir)?),
            restarts: Restarts::default(),
            cpu: 0,
            cpu_moved_at: Instant::now(),
        };
        let mut slots = Vec::new();
        for id in 0..actors {
            slots.push(ActorSlot::new(spawn_actor(&actor_bin, dir, &learner.namespace, (id, actors), generation, 0)?));
        }
        let config = learner::run_dir::read_config(dir)?;
        Ok(Supervisor {
            dir,
            actors,
            lock,
            learner_bin,
            actor_bin,
            stop,
            generation,
            learner,
            learner_restarts: 0,
            slots,
            actor_restarts: 0,
            stall: Duration::from_secs_f64(config.train.actor_stall_s),
            stop_sent: false,
            no_actor_left: false,
            actor_cannot_run: None,
            actor_gave_up: None,
            learner_stopped_said: false,
            learner_gave_up: None,
            evaluator,
        })
    }

    /// The learner's epoch lines: progress, and each actor's transitions so far (its stall clock).
    fn take_lines(&mut self, progress: &mut dyn FnMut(&serde_json::Map<String, Value>)) {
        while let Ok(line) = self.learner.lines.try_recv() {
            if let Ok(Value::Object(m)) = serde_json::from_str::<Value>(&line) {
                for (id, slot) in self.slots.iter_mut().enumerate() {
                    let sent = m
                        .get(common::metrics::ACTORS_TRANSITIONS)
                        .and_then(|a| a.get(id.to_string()))
                        .and_then(Value::as_u64);
                    if sent.is_some_and(|n| n > slot.sent) {
                        (slot.sent, slot.progress_at) = (sent.unwrap_or(0), Instant::now());
                    }
                }
                progress(&m);
            }
        }
    }

    /// A stopped learner stalls every actor: say so once instead of killing them, and pause
    /// the stall clock while the learner cannot take anything.
    fn watch_learner_stopped(&mut self) {
        let stopped = process_state(self.learner.child.id()) == Some('T');
        if stopped && !self.learner_stopped_said {
            common::say!("launcher: the learner (pid {}) is stopped; actors wait for it", self.learner.child.id());
        }
        self.learner_stopped_said = stopped;
        if stopped {
            self.slots.iter_mut().for_each(|s| s.progress_at = Instant::now());
        }
    }

    /// Kills an actor that sent nothing for `stall` and used no CPU for as long (stopped, hung),
    /// or sent nothing for `BUSY_STALLS` × `stall` while using CPU (busy without result); it is
    /// then restarted as if it had died. One that is merely slow, starved of CPU by other work
    /// on the machine, keeps running: killing it would only spend its restarts.
    fn kill_stalled_actors(&mut self) {
        if self.stop_sent || self.learner_stopped_said {
            return;
        }
        for (id, slot) in self.slots.iter_mut().enumerate() {
            let Some(child) = &mut slot.child else { continue };
            let (state, cpu) = process_stat(child.id()).unwrap_or(('?', slot.cpu));
            if cpu != slot.cpu {
                (slot.cpu, slot.cpu_moved_at) = (cpu, Instant::now());
            }
            if let Some(why) = stalled(slot.progress_at.elapsed(), slot.cpu_moved_at.elapsed(), self.stall) {
                common::say!("launcher: actor {id} sent nothing for {why} (state {state}); killing it");
                let _ = child.kill();
                slot.progress_at = Instant::now();
            }
        }
    }

    /// Whether the learner exited; one killed by a signal (not by us) is restarted from its
    /// last checkpoint with new actors, up to `MAX_LEARNER_RESTARTS`.
    fn learner_exit(&mut self) -> Result<LearnerExit> {
        use std::os::unix::process::ExitStatusExt;
        let Some(status) = self.learner.child.try_wait()? else { return Ok(LearnerExit::Running) };
        let killed = status.signal().is_some() && !self.stop_sent && !self.stop.load(Ordering::Relaxed);
        if !killed || self.learner_restarts >= MAX_LEARNER_RESTARTS {
            if killed {
                let why = format!("the learner died ({status}); restart limit {MAX_LEARNER_RESTARTS} reached");
                common::say!("launcher: {why}");
                self.learner_gave_up = Some(why);
            }
            return Ok(LearnerExit::Ended(status));
        }
        self.learner_restarts += 1;
        let backoff = Duration::from_millis(500 << self.learner_restarts);
        common::say!(
            "launcher: the learner died ({status}); restart {}/{MAX_LEARNER_RESTARTS} from its last checkpoint in {:.1} s, with new actors",
            self.learner_restarts,
            backoff.as_secs_f64()
        );
        self.kill_actors();
        std::thread::sleep(backoff);
        common::ipc::transport::remove_stale_resources();
        self.generation = common::logs::mcap_log::log_files(self.dir).len() as u32;
        self.learner = spawn_learner(&self.learner_bin, self.dir, self.actors, self.lock)?;
        for (id, slot) in self.slots.iter_mut().enumerate() {
            let ns = &self.learner.namespace;
            slot.started(spawn_actor(&self.actor_bin, self.dir, ns, (id as u32, self.actors), self.generation, 0)?);
            slot.restarts.at = None;
        }
        Ok(LearnerExit::Restarted)
    }

    /// Ctrl-C/SIGTERM: the learner is told to stop (final checkpoint, MCAP finished).
    fn forward_stop(&mut self) {
        if self.stop.load(Ordering::Relaxed) && !self.stop_sent {
            common::say!("launcher: stopping (final checkpoint, MCAP finished)");
            terminate(&self.learner.child);
            self.stop_sent = true;
        }
    }

    /// Notes exited actors and starts each again after its backoff, up to `MAX_RESTARTS`.
    fn tend_actors(&mut self) -> Result<()> {
        for (id, slot) in self.slots.iter_mut().enumerate() {
            if let Some(child) = &mut slot.child
                && let Some(s) = child.try_wait()?
            {
                slot.child = None;
                if self.stop_sent {
                    continue;
                }
                if s.success() {
                    // Its last transition is taken (an actor ends only then).
                    slot.finished = true;
                    continue;
                }
                let log = self.dir.join(format!("actor{id}.log"));
                if s.code() == Some(common::ipc::transport::EXIT_NO_SHARED_MEMORY.into()) {
                    // A restart would fail the same way: the run stops with the actor's reason.
                    let reason = last_error(&log).unwrap_or_else(|| "no room in /dev/shm".into());
                    self.actor_cannot_run.get_or_insert(reason);
                    slot.restarts.use_up();
                    continue;
                }
                let Some(backoff) = slot.restarts.schedule() else {
                    common::say!(
                        "launcher: actor {id} exited ({s}); restart limit {MAX_RESTARTS} reached, not restarting"
                    );
                    self.actor_gave_up.get_or_insert_with(|| gave_up(&format!("actor {id}"), &log));
                    continue;
                };
                common::say!(
                    "launcher: actor {id} exited ({s}); restart {}/{MAX_RESTARTS} in {:.1} s",
                    slot.restarts.done + 1,
                    backoff.as_secs_f64()
                );
            }
            if slot.restarts.due() {
                self.actor_restarts += 1;
                common::ipc::transport::remove_stale_resources();
                let ns = &self.learner.namespace;
                let (generation, n) = (self.generation, slot.restarts.done);
                slot.started(spawn_actor(&self.actor_bin, self.dir, ns, (id as u32, self.actors), generation, n)?);
            }
        }
        Ok(())
    }

    /// Restarts a dead evaluator after its backoff (up to `MAX_RESTARTS`, then the learner is
    /// stopped: its validations could never come), and kills one whose CPU time stands still while
    /// a validation waits on it.
    fn tend_evaluator(&mut self) -> Result<()> {
        let e = &mut self.evaluator;
        if let Some(child) = &mut e.child {
            if let Some(status) = child.try_wait()? {
                e.child = None;
                if !self.stop_sent {
                    let Some(backoff) = e.restarts.schedule() else {
                        let why = gave_up("the evaluator", &self.dir.join("evaluator.log"));
                        common::say!("launcher: {why}");
                        terminate(&self.learner.child);
                        self.stop_sent = true;
                        self.learner_gave_up = Some(why);
                        return Ok(());
                    };
                    common::say!(
                        "launcher: the evaluator exited ({status}); restart {}/{MAX_RESTARTS} in {:.1} s",
                        e.restarts.done + 1,
                        backoff.as_secs_f64()
                    );
                }
            } else if !self.learner_stopped_said {
                let (state, cpu) = process_stat(child.id()).unwrap_or(('?', e.cpu));
                if cpu != e.cpu || learner::evaluator::pending(self.dir).is_empty() {
                    (e.cpu, e.cpu_moved_at) = (cpu, Instant::now());
                }
                if e.cpu_moved_at.elapsed() > self.stall {
                    common::say!(
                        "launcher: the evaluator used no CPU for {:.0} s with a validation waiting (state {state}); killing it",
                        self.stall.as_secs_f64()
                    );
                    let _ = child.kill();
                    e.cpu_moved_at = Instant::now();
                }
            }
        }
        if e.restarts.due() {
            (e.cpu, e.cpu_moved_at) = (0, Instant::now());
            e.child = Some(spawn_evaluator(&self.learner_bin, self.dir)?);
        }
        Ok(())
    }

    /// An actor used up its restarts: the run takes every actor's batches in turn, so it cannot
    /// go on; the learner stops with its checkpoint.
    fn stop_without_actors(&mut self) {
        let gone = |s: &ActorSlot| s.child.is_none() && s.restarts.at.is_none() && !s.finished;
        if !self.stop_sent && self.slots.iter().any(gone) {
            if self.actor_cannot_run.is_none() {
                common::say!("launcher: an actor reached its restart limit {MAX_RESTARTS}; stopping the learner");
            }
            terminate(&self.learner.child);
            self.stop_sent = true;
            self.no_actor_left = true;
        }
    }

    fn kill_actors(&mut self) {
        for slot in &mut self.slots {
            if let Some(child) = &mut slot.child {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }

    /// After the learner's end: its last lines, the actors stopped for good (they may be
    /// waiting on a learner that is gone), the ending recorded in summary.json.
    fn finish(
        mut self,
        status: ExitStatus,
        progress: &mut dyn FnMut(&serde_json::Map<String, Value>),
    ) -> Result<ExitStatus> {
        while let Ok(line) = self.learner.lines.recv_timeout(Duration::from_millis(200)) {
            if let Ok(Value::Object(m)) = serde_json::from_str::<Value>(&line) {
                progress(&m);
            }
        }
        self.kill_actors();
        if let Some(child) = &mut self.evaluator.child {
            let _ = child.kill();
            let _ = child.wait();
        }
        common::ipc::transport::remove_stale_resources();
        let no_actor = self.no_actor_left.then(|| match (&self.actor_cannot_run, &self.actor_gave_up) {
            (Some(why), _) | (None, Some(why)) => why.clone(),
            (None, None) => format!(
                "an actor failed {MAX_RESTARTS} restarts (see {}/actor<N>.log); the learner stopped with its checkpoint",
                self.dir.display()
            ),
        });
        let failure = no_actor.as_ref().or(self.learner_gave_up.as_ref());
        record_ending(self.dir, self.actor_restarts, self.learner_restarts, failure)?;
        if let Some(why) = no_actor {
            bail!(why);
        }
        Ok(status)
    }
}

/// The learner writes summary.json; the restart counts are the launcher's to add, and so is the
/// failure when the launcher gave up (no actor left, or the learner's restarts used up: then
/// the learner wrote none), as status "failed" with the reason.
fn record_ending(dir: &Path, restarts: u64, learner_restarts: u32, failure: Option<&String>) -> Result<()> {
    let path = dir.join(learner::run_dir::SUMMARY_FILE);
    let mut v: Value = match common::files::read_text(&path) {
        Ok(text) => serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?,
        Err(_) if failure.is_some() => serde_json::json!({}),
        Err(_) => return Ok(()),
    };
    v["actor_restarts"] = restarts.into();
    v["learner_restarts"] = learner_restarts.into();
    if let Some(why) = failure {
        v["status"] = "failed".into();
        v["error"] = why.as_str().into();
    }
    write_atomic(&path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    Ok(())
}

/// The last `error: ` line a child process wrote to its log, without the prefix.
fn last_error(log: &Path) -> Option<String> {
    let text = common::files::read_text(log).ok()?;
    text.lines().rev().find_map(|l| l.strip_prefix("error: ")).map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_actor_is_stalled_when_silent_and_idle_or_silent_for_five_stalls() {
        let s = |secs: u64| Duration::from_secs(secs);
        assert_eq!(stalled(s(3), s(3), s(2)).as_deref(), Some("2 s"));
        // Starved of CPU or waiting on a slow learner: it still runs, so it is spared...
        assert_eq!(stalled(s(3), s(0), s(2)), None);
        assert_eq!(stalled(s(10), s(1), s(2)), None);
        // ... up to five stall times.
        assert_eq!(stalled(s(11), s(1), s(2)).as_deref(), Some("10 s while using CPU"));
        assert_eq!(stalled(s(1), s(100), s(2)), None);
    }

    #[test]
    fn process_stat_reads_state_and_cpu_time() {
        let me = std::process::id();
        // The whole process's CPU time (its state is the main thread's, here waiting on this one).
        let (_, before) = process_stat(me).unwrap();
        // Burn ~0.2 s of CPU: clock ticks are 10 ms.
        let start = Instant::now();
        let mut x = 0u64;
        while start.elapsed() < Duration::from_millis(200) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let (_, after) = process_stat(me).unwrap();
        assert!(after > before, "{before} -> {after}");
        let mut sleeper = Command::new("sleep").arg("30").spawn().unwrap();
        let pid = sleeper.id();
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(process_stat(pid).map(|(s, _)| s), Some('S'));
        let _ = Command::new("kill").args(["-STOP", &pid.to_string()]).status();
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(process_stat(pid).map(|(s, _)| s), Some('T'));
        sleeper.kill().unwrap();
        sleeper.wait().unwrap();
    }
}
