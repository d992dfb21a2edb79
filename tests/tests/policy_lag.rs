//! The distributed mode gives one answer per config and seed (`common::ipc::policy_lag`), with real
//! processes: lockstep (`train.policy_lag = 0`, one actor) is the single-process run bit for bit,
//! on a DIAYN and a fine-tuning config; two actors at lag 4 give the same metrics every time —
//! beside a process that burns a core, and through a SIGKILL of an actor, of the learner and of the
//! evaluator, and an evaluator stopped until the launcher kills it.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use integration_tests::{
    binary, epochs_written, launcher, metrics_without_time, processes_with, send_signal, wait_for,
};
use serde_json::Value;

/// DIAYN at a tiny budget, a checkpoint every 2 epochs (a killed learner resumes from one).
const TINY: &str = concat!(
    "mode = \"diayn\"\nseed = 3\n",
    integration_tests::small_diayn_nets!(),
    r#"[train]
epochs = 8
steps_per_epoch = 300
eval_every = 2
eval_max_steps = 50
checkpoint_every = 2
actor_stall_s = 2.0
"#
);

fn write_config(root: &Path, name: &str, text: &str) -> String {
    let path = root.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// What a run is made to go through.
#[derive(Clone, Copy, PartialEq)]
enum Trouble {
    None,
    /// A process burning a core throughout.
    BusyMachine,
    /// Actor 0 and the evaluator SIGKILLed after the first epoch, the learner after the third,
    /// then the evaluator stopped (SIGSTOP) until the launcher kills it for the stall.
    Kills,
}

/// Runs `config` in `dir` (`actors` none: inline) through `trouble`; returns its summary.
fn run(config: &str, dir: &Path, actors: Option<&str>, sets: &[&str], trouble: Trouble) -> Value {
    let mut args = vec!["run", config, "--run-dir", dir.to_str().unwrap()];
    match actors {
        Some(n) => args.extend(["--actors", n]),
        None => args.push("--inline"),
    }
    for s in sets {
        args.extend(["--set", s]);
    }
    let burner = (trouble == Trouble::BusyMachine)
        .then(|| Command::new("sh").args(["-c", "while :; do :; done"]).spawn().expect("sh"));
    let child =
        Command::new(binary("launcher")).args(&args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    if trouble == Trouble::Kills {
        let needle = dir.to_str().unwrap().to_string();
        assert!(wait_for(Duration::from_secs(60), || epochs_written(dir) >= 1), "no epoch finished");
        let find = |what: &str| processes_with(&needle).into_iter().find(|(_, c)| c.contains(what)).map(|(p, _)| p);
        send_signal(find("--actor-id 0 ").expect("actor 0"), "9");
        send_signal(find("--evaluate").expect("the evaluator"), "9");
        assert!(wait_for(Duration::from_secs(60), || epochs_written(dir) >= 3), "no third epoch");
        send_signal(find("--namespace").expect("the learner"), "9");
        assert!(wait_for(Duration::from_secs(60), || epochs_written(dir) >= 4), "no fourth epoch");
        assert!(wait_for(Duration::from_secs(10), || find("--evaluate").is_some()), "no evaluator");
        send_signal(find("--evaluate").expect("the evaluator"), "STOP");
    }
    let out = child.wait_with_output().unwrap();
    if let Some(mut b) = burner {
        let _ = b.kill();
        let _ = b.wait();
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    if trouble == Trouble::Kills {
        assert!(stderr.contains("launcher: actor 0 exited (signal: 9 (SIGKILL))"), "{stderr}");
        assert!(stderr.contains("launcher: the learner died (signal: 9 (SIGKILL)); restart 1/3"), "{stderr}");
        assert!(stderr.contains("launcher: the evaluator exited (signal: 9 (SIGKILL)); restart 1/5"), "{stderr}");
        assert!(
            stderr.contains(
                "launcher: the evaluator used no CPU for 2 s with a validation waiting (state T); killing it"
            ),
            "{stderr}"
        );
    }
    if actors.is_some() {
        assert!(!dir.join("eval").exists(), "no validation snapshot is left");
    }
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["status"], "finished", "{summary}");
    // Nothing lost or taken twice: the MCAP log holds what the summary counts.
    let out = launcher(&["inspect", dir.to_str().unwrap(), "--json"]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["transitions"], summary["transitions_inserted"]);
    assert_eq!(summary["dropped"], 0);
    summary
}

/// The metrics as text, one line per epoch, `time/*` left out.
fn metrics(dir: &Path) -> Vec<String> {
    metrics_without_time(dir).iter().map(Value::to_string).collect()
}

fn same_metrics(a: &Path, b: &Path) {
    let (ma, mb) = (metrics(a), metrics(b));
    assert_eq!(ma.len(), mb.len(), "{} vs {}", a.display(), b.display());
    for (epoch, (x, y)) in ma.iter().zip(&mb).enumerate() {
        assert_eq!(x, y, "epoch {}: {} vs {}", epoch + 1, a.display(), b.display());
    }
}

const LOCKSTEP: [&str; 2] = ["train.policy_lag=0", "train.weights_every=1"];

#[test]
fn lockstep_with_one_actor_is_the_inline_run_bit_for_bit() {
    let root = integration_tests::scratch_dir("lag-lockstep");
    let diayn = write_config(&root, "diayn.toml", TINY);
    let inline = root.join("diayn-inline");
    run(&diayn, &inline, None, &[], Trouble::None);
    for (name, trouble) in [("diayn-lockstep", Trouble::None), ("diayn-lockstep-killed", Trouble::Kills)] {
        let dir = root.join(name);
        let summary = run(&diayn, &dir, Some("1"), &LOCKSTEP, trouble);
        assert_eq!(summary["mode"], "distributed");
        assert_eq!(summary["schedule"], serde_json::json!({"actors": 1, "envs": 1, "lag": 0, "every": 1}));
        same_metrics(&inline, &dir);
    }
    let inline_summary = integration_tests::json_file(&inline.join("summary.json"));
    assert_eq!(inline_summary["mode"], "inline");

    // Fine-tuning the DIAYN agent on the running task: its own objective, validation and skill choice.
    let policy: PathBuf = inline.join("checkpoint.ckpt");
    let text = format!(
        "{}[finetune]\npolicy = {:?}\n",
        TINY.replace("mode = \"diayn\"", "mode = \"finetune\""),
        policy.to_str().unwrap()
    );
    let finetune = write_config(&root, "finetune.toml", &text);
    let inline = root.join("finetune-inline");
    run(&finetune, &inline, None, &[], Trouble::None);
    let dir = root.join("finetune-lockstep");
    run(&finetune, &dir, Some("1"), &LOCKSTEP, Trouble::None);
    same_metrics(&inline, &dir);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn two_actors_at_a_fixed_lag_give_one_answer_busy_or_killed() {
    let root = integration_tests::scratch_dir("lag-two-actors");
    let config = write_config(&root, "diayn.toml", TINY);
    let sets = ["train.policy_lag=4"];
    let first = root.join("first");
    let summary = run(&config, &first, Some("2"), &sets, Trouble::None);
    assert_eq!(summary["schedule"], serde_json::json!({"actors": 2, "envs": 1, "lag": 4, "every": 1}));
    assert_eq!(summary["per_actor"], serde_json::json!({"0": 1200, "1": 1200}));
    for (name, trouble) in [("busy", Trouble::BusyMachine), ("killed", Trouble::Kills)] {
        let dir = root.join(name);
        let summary = run(&config, &dir, Some("2"), &sets, trouble);
        same_metrics(&first, &dir);
        if trouble == Trouble::Kills {
            assert_eq!((summary["learner_restarts"].as_u64(), summary["actor_restarts"].as_u64()), (Some(1), Some(1)));
        }
    }
    // The lag is the configured one: every transition past the warm-up acted with the weights
    // 4 updates old.
    let out = launcher(&["inspect", first.to_str().unwrap(), "--json"]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["policy_lag"]["max"], 4);
    // Another lag is another run.
    let other = root.join("other");
    run(&config, &other, Some("2"), &["train.policy_lag=8"], Trouble::None);
    assert_ne!(metrics(&first), metrics(&other));
    std::fs::remove_dir_all(&root).unwrap();
}

/// A lag whose versions would not fit the shared memory kept for them, and lags that are not
/// counts, are refused in one line naming the key, before any directory is made.
#[test]
fn a_bad_policy_lag_is_one_line_and_nothing_made() {
    let root = integration_tests::scratch_dir("lag-bad");
    let config = write_config(&root, "diayn.toml", TINY);
    let dir = root.join("run");
    for (set, want) in [
        ("train.policy_lag=-1", "train.policy_lag: invalid value: integer `-1`, expected usize"),
        ("train.policy_lag=1.5", "train.policy_lag: invalid type: floating point `1.5`, expected usize"),
        ("train.policy_lag=100000", "train.policy_lag must be at most 10000, not 100000"),
    ] {
        let out = launcher(&["run", &config, "--actors", "2", "--run-dir", dir.to_str().unwrap(), "--set", set]);
        assert_eq!(out.status.code(), Some(1));
        assert_eq!(String::from_utf8_lossy(&out.stderr).trim_end(), format!("error: {config}: {want}"));
        assert!(!dir.exists());
    }
    let out = launcher(&[
        "run",
        &config,
        "--actors",
        "2",
        "--run-dir",
        dir.to_str().unwrap(),
        "--set",
        "train.policy_lag=5000",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim_end(),
        "error: train.policy_lag 5000 with train.weights_every 1 and 2 actors of 1 envs keeps 5007 policy versions in shared memory, more than 256: raise train.weights_every"
    );
    assert!(!dir.exists());
    std::fs::remove_dir_all(&root).unwrap();
}

/// The pipeline on actor processes in lockstep (`pipeline.actors = 1`, `train.policy_lag = 0`):
/// every stage's metrics and the report's numbers are the inline pipeline's.
#[test]
fn a_lockstep_pipeline_gives_the_inline_pipelines_numbers() {
    let root = integration_tests::scratch_dir("lag-pipeline");
    let mut reports = Vec::new();
    for (name, actors) in [("inline", 0), ("lockstep", 1)] {
        let folder = root.join(name);
        std::fs::create_dir_all(&folder).unwrap();
        let text = integration_tests::TINY_PIPELINE
            .replace("seeds = [5]", &format!("seeds = [5]\nactors = {actors}"))
            .replace("checkpoint_every = 2", "checkpoint_every = 2\npolicy_lag = 0");
        let config = write_config(&folder, "pipeline.toml", &text);
        let dir = folder.join("runs");
        let out = launcher(&["pipeline", &config, "--run-dir", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        reports.push(dir);
    }
    let stages: Vec<_> = std::fs::read_dir(reports[0].join("seed5"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| reports[0].join("seed5").join(n).join("metrics.jsonl").exists())
        .collect();
    assert_eq!(stages.len(), 9, "every trained stage of the tiny pipeline: {stages:?}");
    for stage in &stages {
        let (a, b) = (reports[0].join("seed5").join(stage), reports[1].join("seed5").join(stage));
        same_metrics(&a, &b);
        assert_eq!(integration_tests::json_file(&b.join("summary.json"))["mode"], "distributed", "{stage:?}");
    }
    // The report, but for its wall-clock column and the config's folder.
    let report = |dir: &Path| -> Vec<String> {
        let folder = dir.parent().unwrap().to_str().unwrap().to_string();
        std::fs::read_to_string(dir.join("report.md"))
            .unwrap()
            .replace(&folder, "FOLDER")
            .lines()
            .map(|l| match l.starts_with("| 5 | ") {
                true => l.rsplitn(3, '|').nth(2).unwrap_or(l).to_string(),
                false => l.to_string(),
            })
            .collect()
    };
    assert_eq!(report(&reports[0]), report(&reports[1]));
    std::fs::remove_dir_all(&root).unwrap();
}
