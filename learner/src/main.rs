//! `learner --run-dir DIR --namespace NS --actors N`: the learner process of a distributed run (the
//! launcher starts it; see `learner::process`); `learner --evaluate --run-dir DIR`: its evaluator
//! process (`learner::evaluator`).
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    common::sim::mujoco_log::install();
    common::nets::nn::flush_denormals();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    if args.first().map(String::as_str) == Some("--evaluate") {
        let Some(dir) = value("--run-dir") else {
            common::say!("usage: learner --evaluate --run-dir DIR (started by `launcher run`)");
            return ExitCode::from(2);
        };
        return match learner::evaluator::run_evaluator(&PathBuf::from(dir)) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                common::say!("error: evaluator: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    let actors = value("--actors").and_then(|v| v.parse::<u32>().ok()).filter(|a| (1..=16).contains(a));
    let (Some(dir), Some(ns), Some(actors)) = (value("--run-dir"), value("--namespace"), actors) else {
        common::say!("usage: learner --run-dir DIR --namespace NS --actors N (started by `launcher run`)");
        return ExitCode::from(2);
    };
    match learner::process::run_learner(&PathBuf::from(dir), &ns, actors) {
        Ok(summary) => {
            common::say!("learner: done, {} transitions, {} updates", summary.transitions_inserted, summary.updates);
            ExitCode::SUCCESS
        }
        Err(e) => {
            common::say!("error: learner: {e:#}");
            ExitCode::FAILURE
        }
    }
}
