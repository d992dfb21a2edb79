//! Lines for the person watching: `say!` to stderr and `say_out!` to stdout for commands that
//! train, `out!` for commands that only print, and what a closed pipe does to a process.
//!
//! A process that trains must outlive whoever reads its stderr: a pipeline stage whose scheduler
//! was killed (its stderr is a pipe to the scheduler), `launcher run … 2>&1 | tee log` whose tee
//! died, a learner under a launcher that is gone. Under SIGPIPE's default disposition the next
//! progress line kills such a process; with SIGPIPE ignored (Rust's default) `eprintln!` panics
//! on the broken pipe instead. Either way it dies before its final checkpoint and summary. So
//! processes that train ignore SIGPIPE and write their lines with `say!`, which drops a line
//! nobody can read (or a full disk refuses) and goes on; short commands that only print (`report`,
//! `inspect`, `--status`) end quietly on a closed pipe like any Unix tool.

/// `eprintln!` that never panics: a line that cannot be written (a broken pipe, a full disk) is
/// dropped, so the run goes on to save its results.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), $($arg)*);
    }};
}

/// `println!` that never panics, for the last line of a command that trains (its results are on
/// disk by then; a reader that went away misses only the line).
#[macro_export]
macro_rules! say_out {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stdout(), $($arg)*);
    }};
}

/// `println!` for commands that only print: a line that cannot be written (stdout on a full disk)
/// is an `io::Error` saying so, for `?`, instead of a panic. (A closed pipe ends such a command by
/// SIGPIPE before the write returns.)
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        ::std::writeln!(::std::io::stdout(), $($arg)*)
            .map_err(|e| ::std::io::Error::new(e.kind(), ::std::format!("cannot write to stdout: {e}")))
    }};
}

/// A closed pipe ends this process quietly (SIGPIPE's default disposition), as for any Unix
/// tool (`launcher report … | head -1`). Only for commands that hold no run open; call it before
/// any thread starts.
pub fn end_on_closed_pipe() {
    // SAFETY: signal(2) setting a disposition, before other threads exist.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// A write to a closed pipe fails with EPIPE instead of killing this process (Rust's own start-up
/// disposition), for processes that train; their lines go through `say!`.
pub fn outlive_closed_pipe() {
    // SAFETY: signal(2) setting a disposition, before other threads exist.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
}
