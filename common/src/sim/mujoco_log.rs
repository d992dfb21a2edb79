//! Routes MuJoCo's warnings and errors to stderr as one `mujoco: ...` line each; info and debug
//! messages (compile timings and such) are dropped.

use mujoco_rs::prelude::{MjLogMessage, MjtLogLevel, set_log_handler};

/// Gymnasium's half_cheetah.xml uses `settotalmass`, which MuJoCo 3.17 reports as deprecated at
/// every load; the model is kept byte-identical to Gymnasium's, so this one notice is dropped.
const KNOWN_ASSET_NOTICE: &str = "compiler attribute 'settotalmass' is deprecated";

fn handler(message: &MjLogMessage) {
    let level = match message.level() {
        MjtLogLevel::mjLOG_WARNING => "warning",
        MjtLogLevel::mjLOG_ERROR => "error",
        _ => return,
    };
    let subject = message.subject();
    // An unstable simulation is reported by `Env::step` as an error; the warning would repeat it.
    if subject.contains(KNOWN_ASSET_NOTICE) || subject.contains("The simulation is unstable") {
        return;
    }
    crate::say!("mujoco: {level}: {}", subject.split_whitespace().collect::<Vec<_>>().join(" "));
}

/// Installs the handler. Call first thing in `main`, before any thread loads a model or steps.
pub fn install() {
    // SAFETY: called at the start of main, before any other thread exists.
    unsafe { set_log_handler(handler) };
}
