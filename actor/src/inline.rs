//! The single-process mode (`launcher run --inline`, the pipeline's inline stages): this crate's
//! actor loop and the learner's run loop in one thread, no IPC — the same two components the
//! distributed mode runs in separate processes (`process`, and the learner's `process`), so both
//! modes learn alike and a seed gives the same run every time.

use std::path::Path;

use anyhow::Result;
use common::config::Config;
use learner::run::RunLoop;
use learner::run_dir::Summary;
use serde_json::{Map, Value};

use crate::worker::ActorLoop;

/// Runs the whole config in `dir` (claimed) in this thread — a new run, or the continuation of
/// the one there: the actor loop steps, the run loop takes each transition. Once `stop` is set
/// the run ends at the next env step, `Status::Interrupted`.
pub fn run_inline(
    config: &Config,
    dir: &Path,
    progress: &mut dyn FnMut(&Map<String, Value>),
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Summary> {
    let (mut run, resumed) = RunLoop::open(config, dir, None)?;
    let mut actor = ActorLoop::new(config, 0, common::seeds::actor_loop(config.seed, 0))?;
    if let Some(state) = resumed.actors.first()
        && let Err(e) = actor.restore(state, config)
    {
        return Err(run.fail(anyhow::anyhow!("{}: cannot resume the actor loop: {e}", dir.display())));
    }
    // Lines a distributed run held back for its evaluator: validated here, from their snapshots.
    match run.release() {
        Ok(lines) => lines.iter().for_each(&mut *progress),
        Err(e) => return Err(run.fail(e)),
    }
    let mut fresh = resumed.pending;
    let mut taken = 0;
    loop {
        // Take the batch the actor stepped; an epoch may end inside it, and its checkpoint then
        // holds the rest of the batch.
        while taken < fresh.len() && !run.done() {
            taken += 1;
            match run.accept(&fresh[taken - 1]) {
                Ok(lines) => lines.iter().for_each(&mut *progress),
                Err(e) => return Err(run.fail(e)),
            }
            if run.checkpoint_due()
                && let Err(e) = run.save(vec![actor.snapshot()], &fresh[taken..])
            {
                return Err(run.fail(e));
            }
        }
        if run.done() || stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
        fresh.clear();
        taken = 0;
        let (version, started) = (run.version(), std::time::Instant::now());
        if let Err(e) = actor.step(run.policy_params(), version, |t| fresh.push(*t)) {
            return Err(run.fail(e.into()));
        }
        run.waited(started.elapsed());
    }
    let state = actor.snapshot();
    run.finish(Some((vec![state], Vec::new())), 0)
}
