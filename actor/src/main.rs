//! `actor --run-dir DIR --namespace NS --actor-id A --actors N [--incarnation K] [--generation G]`: one actor process of a
//! distributed run (the launcher starts it; see `actor::process`).
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    common::sim::mujoco_log::install();
    common::nets::nn::flush_denormals();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let parsed = (
        value("--run-dir"),
        value("--namespace"),
        value("--actor-id").and_then(|v| v.parse::<u32>().ok()),
        value("--incarnation").map_or(Some(0), |v| v.parse::<u32>().ok()),
        value("--generation").map_or(Some(0), |v| v.parse::<u32>().ok()),
        value("--actors").and_then(|v| v.parse::<u32>().ok()).filter(|n| (1..=16).contains(n)),
    );
    let (Some(dir), Some(ns), Some(id), Some(incarnation), Some(generation), Some(actors)) = parsed else {
        common::say!(
            "usage: actor --run-dir DIR --namespace NS --actor-id A --actors N [--incarnation K] [--generation G] (started by `launcher run`)"
        );
        return ExitCode::from(2);
    };
    if id >= actors {
        common::say!("error: --actor-id {id} is not below --actors {actors}");
        return ExitCode::from(2);
    }
    match actor::process::run_actor(&PathBuf::from(dir), &ns, id, actors, generation, incarnation) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            common::say!("error: actor {id}: {e}");
            match e {
                actor::process::ActorError::Transport(t) if t.is_no_room() => {
                    ExitCode::from(common::ipc::transport::EXIT_NO_SHARED_MEMORY)
                }
                _ => ExitCode::FAILURE,
            }
        }
    }
}
