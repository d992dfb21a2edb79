//! Ctrl-C and SIGTERM: one set of flags for the whole launcher process, installed once. A run
//! asked to stop ends at its next env step (inline) or tells its learner (distributed), writes a
//! checkpoint and `summary.json` with `status = "interrupted"`, and the command exits 128 + the
//! signal number (130 for SIGINT, 143 for SIGTERM), so neither a user nor a pipeline mistakes it
//! for a finished run.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};

struct Flags {
    any: Arc<AtomicBool>,
    int: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

static FLAGS: OnceLock<Flags> = OnceLock::new();

fn flags() -> Result<&'static Flags> {
    if let Some(f) = FLAGS.get() {
        return Ok(f);
    }
    let f = Flags { any: Arc::default(), int: Arc::default(), term: Arc::default() };
    for (sig, flag) in [(SIGINT, &f.int), (SIGTERM, &f.term), (SIGINT, &f.any), (SIGTERM, &f.any)] {
        signal_hook::flag::register(sig, flag.clone()).context("cannot install signal handlers")?;
    }
    Ok(FLAGS.get_or_init(|| f))
}

/// The flag that turns true on SIGINT or SIGTERM (handlers installed on first use).
pub fn flag() -> Result<&'static AtomicBool> {
    Ok(&flags()?.any)
}

/// The signal that asked this process to stop, if one did.
pub fn requested() -> Option<i32> {
    let f = FLAGS.get()?;
    match (f.int.load(Ordering::Relaxed), f.term.load(Ordering::Relaxed)) {
        (true, _) => Some(SIGINT),
        (_, true) => Some(SIGTERM),
        _ => None,
    }
}

/// For work that keeps nothing when cut (a pipeline's report, the pictures it draws): once the
/// handlers are in place (a pipeline installs them; a lone `launcher report` or `render` does not
/// and ends by the signal's default action), a stop request ends it as `Interrupted`.
pub fn check(what: impl FnOnce() -> String, hint: impl FnOnce() -> String) -> Result<()> {
    match requested() {
        Some(signal) => Err(Interrupted { what: what(), hint: hint(), signal }.into()),
        None => Ok(()),
    }
}

/// A run that ended on a stop request; `main` turns it into exit code 128 + signal.
#[derive(Debug, thiserror::Error)]
#[error("{what} was interrupted by {}; {hint}", signal_name(*.signal))]
pub struct Interrupted {
    pub what: String,
    pub hint: String,
    pub signal: i32,
}

impl Interrupted {
    pub fn exit_code(&self) -> u8 {
        (128 + self.signal) as u8
    }
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
