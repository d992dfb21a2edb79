//! `learner --run-dir DIR --namespace NS`: the learner process of a distributed run (the
//! launcher starts it; see `learner::process`).
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    common::mujoco_log::install();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let (Some(dir), Some(ns)) = (value("--run-dir"), value("--namespace")) else {
        eprintln!("usage: learner --run-dir DIR --namespace NS (started by `launcher run`)");
        return ExitCode::from(2);
    };
    match learner::process::run_learner(&PathBuf::from(dir), &ns) {
        Ok(summary) => {
            eprintln!("learner: done, {} transitions, {} updates", summary.transitions_inserted, summary.updates);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: learner: {e:#}");
            ExitCode::FAILURE
        }
    }
}
