//! `launcher bench-learning`: seeds run as real `launcher run` processes, a peer's CSVs taken in,
//! the table and curves written; finished seeds reused, an unfinished one (no MCAP log to resume
//! from) run again; SIGINT and SIGKILL stop every run.

use integration_tests::launcher;

const TINY: &str = r#"
mode = "sac"
[env]
kind = "half_cheetah"
[sac]
hidden = [16]
batch_size = 32
min_replay = 200
random_steps = 300
[train]
steps_per_epoch = 500
eval_every = 100
eval_episodes = 1
checkpoint_every = 0
"#;

/// A fresh scratch directory named after `name`, with TINY written in it as tiny.toml.
fn scratch_with_tiny_config(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let root = integration_tests::scratch_dir(&format!("bench-learning-{name}"));
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY).unwrap();
    (root, config)
}

#[test]
fn runs_seeds_beside_a_peer_and_reuses_finished_ones() {
    let (root, config) = scratch_with_tiny_config("test");
    let peer: Vec<String> = (1..=2)
        .map(|s| {
            let p = root.join(format!("peer{s}.csv"));
            std::fs::write(&p, "step,episodic_return,seconds\n1000,-100,2.0\n2000,-50,4.0\n").unwrap();
            p.to_str().unwrap().to_string()
        })
        .collect();
    let out = root.join("bench");
    let args = |seeds: &str| -> Vec<String> {
        let mut a: Vec<String> =
            ["bench-learning", config.to_str().unwrap(), "--out", out.to_str().unwrap()].map(String::from).to_vec();
        a.extend(["--seeds", seeds, "--steps", "2000", "--jobs", "2", "--reference", "peer"].map(String::from));
        a.extend(["--peer".to_string(), format!("peer={}", peer.join(","))]);
        a
    };
    let run = |a: &[String]| launcher(&a.iter().map(String::as_str).collect::<Vec<_>>());

    let first = run(&args("1,2"));
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    let rows: Vec<&str> = readme.lines().filter(|l| l.starts_with("| peer") || l.starts_with("| tiny")).collect();
    assert_eq!(rows.len(), 2, "{readme}");
    assert!(
        rows[0].starts_with(
            "| peer (peer) | 1,2 | -100 / -100 / -50 | -75 (-75..-75) | [-75, -75] | 1.00× | — | 0.1 | 500 |"
        ),
        "{}",
        rows[0]
    );
    assert!(rows[1].starts_with("| tiny | 1,2 | "), "{}", rows[1]);
    for seed in [1, 2] {
        let metrics = std::fs::read_to_string(out.join(format!("runs/tiny/seed{seed}/metrics.jsonl"))).unwrap();
        assert_eq!(metrics.lines().count(), 4, "2000 steps of 500 per epoch");
        let config = std::fs::read_to_string(out.join(format!("runs/tiny/seed{seed}/config.toml"))).unwrap();
        assert!(config.lines().any(|l| l == format!("seed = {seed}")), "{config}");
    }
    let svg = std::fs::read_to_string(out.join("curves.svg")).unwrap();
    assert!(svg.contains("peer (peer) (2 seeds)") && svg.contains("tiny (2 seeds)"));

    // Again: both seeds reused, nothing rerun.
    let summary = out.join("runs/tiny/seed1/summary.json");
    let before = std::fs::metadata(&summary).unwrap().modified().unwrap();
    let again = run(&args("1,2"));
    assert!(again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("tiny seed 1: finished, reused") && err.contains("tiny seed 2: finished, reused"), "{err}");
    assert_eq!(std::fs::metadata(&summary).unwrap().modified().unwrap(), before);

    // A run directory without a summary (a killed run) is moved aside and run again.
    std::fs::create_dir_all(out.join("runs/tiny/seed3")).unwrap();
    let mut a = args("3");
    a.truncate(a.len() - 2);
    let rerun = run(&a);
    assert!(rerun.status.success(), "{}", String::from_utf8_lossy(&rerun.stderr));
    let err = String::from_utf8_lossy(&rerun.stderr);
    assert!(err.contains("tiny seed 3: unfinished run moved to"), "{err}");
    assert!(out.join("runs/tiny/seed3/summary.json").is_file());
    let aside: Vec<_> = std::fs::read_dir(out.join("runs/tiny"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("seed3.incomplete-"))
        .collect();
    assert_eq!(aside.len(), 1);
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("| tiny | 1,2,3 | "), "the aside directory is not an arm's seed: {readme}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn sigint_and_sigkill_stop_every_run() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let (root, config) = scratch_with_tiny_config("signals");
    for (signal, expect_code) in [("INT", Some(130)), ("KILL", None)] {
        let out = root.join(format!("out{signal}"));
        let mut child = Command::new(integration_tests::binary("launcher"))
            .args(["bench-learning", config.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args(["--seeds", "1,2", "--steps", "500000", "--jobs", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Both runs started: their metrics files exist.
        let start = Instant::now();
        while !(1..=2).all(|s| out.join(format!("runs/tiny/seed{s}/config.toml")).is_file()) {
            assert!(start.elapsed() < Duration::from_secs(60), "runs did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        assert_eq!(integration_tests::processes_with(out.to_str().unwrap()).len(), 3, "the launcher and two runs");
        integration_tests::send_signal(child.id(), signal);
        let status = child.wait().unwrap();
        assert_eq!(status.code(), expect_code);
        if signal == "INT" {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            assert!(
                err.contains(
                    "error: bench-learning tiny was interrupted by SIGINT; each run stopped with its checkpoint"
                ),
                "{err}"
            );
        }
        let start = Instant::now();
        while !integration_tests::processes_with(out.to_str().unwrap()).is_empty() {
            assert!(
                start.elapsed() < Duration::from_secs(5),
                "runs outlived the launcher: {:?}",
                integration_tests::processes_with(out.to_str().unwrap())
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        // Each run stopped cleanly (the launcher's SIGKILL reaches them as SIGTERM): not finished.
        for seed in 1..=2 {
            let summary = integration_tests::json_file(&out.join(format!("runs/tiny/seed{seed}/summary.json")));
            assert_eq!(summary["status"], "interrupted", "{signal}");
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}
