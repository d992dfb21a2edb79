//! The learner process of the distributed mode: takes the actors' transitions over iceoryx2 in the
//! run's fixed order (`common::ipc::policy_lag`: batch by batch, actor by actor), runs the same
//! `RunLoop` as the single-process mode, and broadcasts the policy after every version the actors
//! act with. Each actor's loop state arrives before each of its batches; the learner keeps the one
//! before the first batch it still needs, hands it to a restarted actor (`resume`) and writes it,
//! with the transitions stepped but not taken yet, into every checkpoint. So a run is determined
//! by its config and seed, through actor and learner restarts. Each epoch's metrics go to stdout
//! as one JSON line.

use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use common::config::Config;
use common::ipc::actor_state::ActorState;
use common::ipc::policy_lag::Schedule;
use common::ipc::transport::LearnerPorts;
use common::ipc::wire::{ActorStateHeader, Transition};

use crate::run::{Resumed, RunLoop};
use crate::run_dir::Summary;

/// How long a stopping learner waits for the actors' states its final checkpoint needs; without
/// them it keeps the checkpoint before (the run resumes from there).
const FINAL_STATES_WAIT: Duration = Duration::from_secs(5);

/// How often the learner delivers history to new subscribers and looks for a stop.
const HOUSEKEEPING: Duration = Duration::from_millis(20);

/// What the learner knows of one actor.
struct ActorFeed {
    /// The first of its batches whose transitions have not all been received, and the next
    /// transition expected in it.
    needed: u64,
    index: u64,
    /// Its loop states by the batch they come before, from `needed − 1` on (JSON).
    states: BTreeMap<u64, Vec<u8>>,
    /// The resume point last published: (batch, whether it said "start fresh").
    published: Option<(u64, bool)>,
}

/// The transitions in the run's order: those received and not taken yet, and each actor's place.
struct Feed {
    schedule: Schedule,
    /// Transitions `taken .. filled` of the run, received (or from the checkpoint), not taken.
    ready: VecDeque<Transition>,
    filled: u64,
    total: u64,
    actors: Vec<ActorFeed>,
}

impl Feed {
    fn new(schedule: Schedule, config: &Config, taken: u64, resumed: Resumed) -> Result<Self> {
        let filled = taken + resumed.pending.len() as u64;
        if filled > 0 && resumed.actors.is_empty() {
            bail!("the checkpoint holds no actor state to continue from");
        }
        if !filled.is_multiple_of(schedule.envs) {
            bail!("the checkpoint's transitions end inside a batch ({filled} of batches of {})", schedule.envs);
        }
        let mut actors = Vec::new();
        for a in 0..schedule.actors as u32 {
            let needed = schedule.first_local_from(a, filled / schedule.envs);
            let mut states = BTreeMap::new();
            if let Some(state) = resumed.actors.get(a as usize) {
                states.insert(needed, serde_json::to_vec(state)?);
            }
            actors.push(ActorFeed { needed, index: 0, states, published: None });
        }
        Ok(Feed { schedule, ready: resumed.pending.into(), filled, total: config.total_transitions(), actors })
    }

    /// Publishes `actor`'s resume point if it moved: the state before its first batch still
    /// needed, or the one before that (the batch is then sent again and its copies dropped).
    fn refresh_resume(&mut self, ports: &LearnerPorts, actor: u32) -> Result<()> {
        let f = &mut self.actors[actor as usize];
        let point = [f.needed, f.needed.saturating_sub(1)].into_iter().find(|b| f.states.contains_key(b));
        let (batch, fresh) = match point {
            Some(b) => (b, false),
            None if f.needed == 0 => (0, true),
            None => return Ok(()),
        };
        if f.published != Some((batch, fresh)) {
            let bytes: &[u8] = if fresh { &[] } else { &f.states[&batch] };
            let header = ActorStateHeader { local_batch: batch, fresh: fresh as u64 };
            ports.publish_resume(actor, header, bytes)?;
            f.published = Some((batch, fresh));
        }
        Ok(())
    }

    /// Takes the states `actor` sent.
    fn take_states(&mut self, ports: &LearnerPorts, actor: u32) -> Result<()> {
        let f = &mut self.actors[actor as usize];
        while let Some((header, bytes)) = ports.receive_state(actor)? {
            if header.local_batch + 1 >= f.needed {
                f.states.insert(header.local_batch, bytes);
            }
        }
        self.refresh_resume(ports, actor)
    }

    fn take_all_states(&mut self, ports: &LearnerPorts) -> Result<()> {
        (0..self.schedule.actors as u32).try_for_each(|a| self.take_states(ports, a))
    }

    /// Receives the run's next transition (number `filled`) if its actor has sent it; drops the
    /// copies a restarted actor sends again of transitions already received.
    fn fill_one(&mut self, ports: &LearnerPorts) -> Result<bool> {
        let (g, index) = self.schedule.batch_of(self.filled);
        let (a, local) = self.schedule.actor_of(g);
        // An actor sends each state before its batch: those of the batch are in by now.
        self.take_states(ports, a)?;
        while let Some(m) = ports.receive(a)? {
            match (m.local_batch, m.index as u64).cmp(&(local, index)) {
                std::cmp::Ordering::Less => continue,
                std::cmp::Ordering::Greater => bail!(
                    "actor {a} sent transition {} of its batch {} while the run needs transition {index} of its batch {local}",
                    m.index,
                    m.local_batch
                ),
                std::cmp::Ordering::Equal => {}
            }
            if m.t.actor_id != a {
                bail!("the transitions of actor {a} carry actor id {}", m.t.actor_id);
            }
            self.ready.push_back(m.t);
            self.filled += 1;
            let f = &mut self.actors[a as usize];
            f.index += 1;
            if f.index == self.schedule.envs {
                (f.needed, f.index) = (f.needed + 1, 0);
                let keep = f.needed - 1;
                f.states.retain(|b, _| *b >= keep);
                self.refresh_resume(ports, a)?;
            }
            return Ok(true);
        }
        Ok(false)
    }

    /// The run's next transition, if it has arrived.
    fn next(&mut self, ports: &LearnerPorts) -> Result<Option<Transition>> {
        if self.ready.is_empty() && !self.fill_one(ports)? {
            return Ok(None);
        }
        Ok(self.ready.pop_front())
    }

    /// What a checkpoint after `taken` transitions needs to continue the run exactly: every
    /// transition acted with weights older than the checkpoint's (received and kept as pending),
    /// and each actor's state before its first batch after them. Waits for them (delivering
    /// resume points, so a restarted actor can send them) until `deadline`, or, without one,
    /// until `FINAL_STATES_WAIT` after a stop request; none if they did not come by then.
    fn collect(
        &mut self,
        ports: &LearnerPorts,
        taken: u64,
        mut deadline: Option<Instant>,
    ) -> Result<Option<(Vec<ActorState>, Vec<Transition>)>> {
        let target = (self.schedule.first_batch_acting_with(taken) * self.schedule.envs).min(self.total);
        let target = target.div_ceil(self.schedule.envs) * self.schedule.envs;
        let mut housekeeping = Instant::now();
        loop {
            if self.filled == 0 && target == 0 {
                // Nothing received yet: every actor starts from its seed, as in a new run.
                return Ok(Some((Vec::new(), Vec::new())));
            }
            while self.filled < target && self.fill_one(ports)? {}
            self.take_all_states(ports)?;
            if self.filled >= target && self.actors.iter().all(|f| f.states.contains_key(&f.needed)) {
                let actors = self
                    .actors
                    .iter()
                    .map(|f| serde_json::from_slice(&f.states[&f.needed]).context("an actor's state does not decode"))
                    .collect::<Result<Vec<ActorState>>>()?;
                return Ok(Some((actors, self.ready.iter().copied().collect())));
            }
            if deadline.is_some_and(|d| Instant::now() > d) {
                let missing: Vec<String> = (self.actors.iter().enumerate())
                    .filter(|(_, f)| !f.states.contains_key(&f.needed))
                    .map(|(a, f)| format!("actor {a}'s state before its batch {}", f.needed))
                    .collect();
                common::say!(
                    "learner: had {} of the {target} transitions a checkpoint after {taken} needs{}{}",
                    self.filled,
                    if missing.is_empty() { "" } else { ", not " },
                    missing.join(", ")
                );
                return Ok(None);
            }
            if housekeeping.elapsed() > HOUSEKEEPING {
                ports.update_connections();
                housekeeping = Instant::now();
                if deadline.is_none() && !ports.wait(Duration::ZERO) {
                    deadline = Some(Instant::now() + FINAL_STATES_WAIT);
                }
            }
            std::thread::sleep(Duration::from_micros(100));
        }
    }
}

/// Runs until the configured number of transitions is in, or SIGINT/SIGTERM arrives.
pub fn run_learner(dir: &Path, namespace: &str, actors: u32) -> Result<Summary> {
    let config = crate::run_dir::read_config(dir)?;
    let schedule = Schedule::new(&config, actors);
    let (mut run, resumed) = RunLoop::open(&config, dir, Some(schedule))?;
    let mut feed = match Feed::new(schedule, &config, run.taken(), resumed) {
        Ok(feed) => feed,
        Err(e) => return Err(run.fail(e.context(format!("{}: cannot resume", dir.display())))),
    };
    let ports = match LearnerPorts::open(namespace, run.policy_params().len(), &schedule) {
        Ok(ports) => ports,
        Err(e) => return Err(run.fail(e.into())),
    };
    match serve(&mut run, &mut feed, &ports) {
        Ok(Ending::Done) => run.finish(None, 0),
        Ok(Ending::KeepLastCheckpoint) => run.finish(None, 0),
        Ok(Ending::Stopped) => match feed.collect(&ports, run.taken(), Some(Instant::now() + FINAL_STATES_WAIT)) {
            Ok(None) => {
                match crate::run_dir::has_checkpoint(dir, config.train.keep_checkpoints) {
                    true => common::say!(
                        "learner: the actors' states did not arrive; the run resumes from its last checkpoint"
                    ),
                    // Stopped before any checkpoint could hold every actor's state: run again, it
                    // starts over (the files of this start are set aside, not deleted).
                    false => common::say!(
                        "learner: the actors' states did not arrive before any checkpoint; the run starts over when run again"
                    ),
                }
                run.finish(None, 0)
            }
            Ok(actors) => run.finish(actors, 0),
            Err(e) => Err(run.fail(e)),
        },
        Err(e) => Err(run.fail(e)),
    }
}

/// How the learner's loop ended.
enum Ending {
    Done,
    /// On a stop request: the final checkpoint is to be written.
    Stopped,
    /// On a stop request, after a checkpoint that could not be written: the one before stays.
    KeepLastCheckpoint,
}

fn serve(run: &mut RunLoop, feed: &mut Feed, ports: &LearnerPorts) -> Result<Ending> {
    for a in 0..feed.schedule.actors as u32 {
        feed.refresh_resume(ports, a)?;
    }
    ports.publish_weights(run.policy_params(), run.version(), run.taken())?;
    ports.update_connections();
    let mut housekeeping = Instant::now();
    let mut idle = 0u32;
    let mut waiting_since = None;
    while !run.done() {
        if housekeeping.elapsed() > HOUSEKEEPING {
            ports.update_connections();
            housekeeping = Instant::now();
            if !ports.wait(Duration::ZERO) {
                common::say!("learner: stop requested, finishing");
                return Ok(Ending::Stopped);
            }
            // The evaluator's results: the lines they held back.
            print_lines(&run.release()?);
        }
        if run.transitions_done() {
            // Every transition is in; the last validations are still with the evaluator.
            std::thread::sleep(Duration::from_millis(5));
            continue;
        }
        // What the actors sent is taken off their queues at once (states, and transitions in the
        // run's order), so a stop finds it here even if the actors are gone by then.
        feed.take_all_states(ports)?;
        while feed.fill_one(ports)? {}
        let Some(t) = feed.next(ports)? else {
            // Spin briefly (lockstep waits one env step per transition), then sleep in short steps.
            waiting_since.get_or_insert_with(Instant::now);
            idle += 1;
            if idle > 50 {
                std::thread::sleep(Duration::from_micros(50));
            }
            continue;
        };
        idle = 0;
        if let Some(since) = waiting_since.take() {
            run.waited(since.elapsed());
        }
        let lines = run.accept(&t)?;
        // The last version too: an actor ends once the learner has taken all it sent.
        if feed.schedule.publishes_after(run.taken()) || run.transitions_done() {
            ports.publish_weights(run.policy_params(), run.version(), run.taken())?;
        }
        if run.checkpoint_due() {
            let started = Instant::now();
            let collected = feed.collect(ports, run.taken(), None)?;
            run.waited(started.elapsed());
            let Some((actors, pending)) = collected else {
                common::say!(
                    "learner: stop requested while the actors' states were missing; the run resumes from its last checkpoint"
                );
                return Ok(Ending::KeepLastCheckpoint);
            };
            run.save(actors, &pending)?;
        }
        print_lines(&lines);
    }
    Ok(Ending::Done)
}

/// Each epoch's metrics, one JSON line on stdout for the launcher. If it is gone (a broken pipe)
/// the run goes on until its parent-death SIGTERM stops it cleanly.
fn print_lines(lines: &[serde_json::Map<String, serde_json::Value>]) {
    for m in lines {
        let _ = writeln!(std::io::stdout(), "{}", serde_json::Value::Object(m.clone()));
    }
}
