//! `launcher sweep`: a 2 × 2 grid × 2 seeds as real `launcher run` processes two at a time, one
//! directory per arm and seed with that arm's settings, the report's rows; finished runs reused;
//! Ctrl-C stops every run with its checkpoint and the same command resumes them; bad grids fail
//! before anything starts.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use integration_tests::{TINY_DIAYN, launcher};

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A config as JSON, to compare two of them whole.
fn as_json(c: &common::config::Config) -> serde_json::Value {
    serde_json::to_value(c).unwrap()
}

#[test]
fn a_grid_runs_every_arm_and_seed_reports_them_and_reuses_them() {
    let root = integration_tests::scratch_dir("sweep-grid");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let out = root.join("out");
    let args = [
        "sweep",
        config.to_str().unwrap(),
        "--grid",
        "sac.alpha=0.05,0.2",
        "--grid",
        "sac.hidden=[16],[8,8]",
        "--seeds",
        "0,1",
        "--jobs",
        "2",
        "--set",
        "train.epochs=3",
        "--run-dir",
        out.to_str().unwrap(),
    ];
    let first = launcher(&args);
    assert!(first.status.success(), "{}", stderr(&first));
    assert_eq!(String::from_utf8_lossy(&first.stdout).trim(), out.join("report.md").to_str().unwrap());
    let arms = ["sac.alpha=0.05,sac.hidden=[16]", "sac.alpha=0.05,sac.hidden=[8,8]", "sac.alpha=0.2,sac.hidden=[16]"];
    let arms = [arms[0], arms[1], arms[2], "sac.alpha=0.2,sac.hidden=[8,8]"];
    for arm in arms {
        for seed in [0i64, 1] {
            let dir = out.join(arm).join(format!("seed{seed}"));
            let summary = integration_tests::json_file(&dir.join("summary.json"));
            assert_eq!(summary["status"], "finished", "{}", dir.display());
            assert_eq!(summary["transitions_inserted"], 300, "--set applies to every arm");
            // The run's config is the base with --set, the arm's settings and the seed: nothing else.
            let (alpha, hidden) = arm.split_once(',').unwrap();
            let sets = ["train.epochs=3".to_string(), alpha.into(), hidden.into(), format!("seed={seed}")];
            let want = common::config::Config::load(&config, &sets).unwrap();
            let got = common::config::Config::load(&dir.join("config.toml"), &[]).unwrap();
            assert_eq!(as_json(&got), as_json(&want), "{}", dir.display());
        }
    }
    let err = stderr(&first);
    assert_eq!(err.matches(": started").count(), 8, "{err}");
    assert_eq!(err.matches(": done").count(), 8, "{err}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let rows: Vec<&str> = report.lines().filter(|l| l.starts_with("| sac.")).collect();
    assert_eq!(rows.len(), 4, "{report}");
    for (row, arm) in rows.iter().zip(arms) {
        assert!(row.starts_with(&format!("| {arm} | 2/2 | 0: ")), "{row}");
        // The final value of each seed is its last eval/return.
        let last = integration_tests::metrics_without_time(&out.join(arm).join("seed1")).last().unwrap()["eval/return"]
            .as_f64()
            .unwrap();
        assert!(row.contains(&format!("1: {last:.1}")), "{row} vs {last}");
    }
    assert!(
        std::fs::read_to_string(out.join("curves.svg")).unwrap().contains("sac.alpha=0.2,sac.hidden=[8,8] (2 seeds)")
    );

    // Again: every run reused, none started.
    let again = launcher(&args);
    assert!(again.status.success(), "{}", stderr(&again));
    let err = stderr(&again);
    assert_eq!((err.matches(": finished, reused").count(), err.matches(": started").count()), (8, 0), "{err}");

    // --report-only with a config the runs did not run (another batch size) is refused: its
    // report would set their numbers under that config's name.
    let other = root.join("other.toml");
    std::fs::write(&other, TINY_DIAYN.replace("batch_size = 16", "batch_size = 8")).unwrap();
    let mut report_only = args.to_vec();
    report_only[1] = other.to_str().unwrap();
    report_only.push("--report-only");
    let out_other = launcher(&report_only);
    let want = format!(
        "error: {}: ran another config than {} gives it (sac.batch_size is 16 there, 8 here); use the config it ran\n",
        out.join(arms[0]).join("seed0").display(),
        other.display()
    );
    assert_eq!((out_other.status.code(), stderr(&out_other)), (Some(1), want));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_grids_fail_before_any_run_starts() {
    let root = integration_tests::scratch_dir("sweep-bad");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let out = root.join("out");
    let cases: [(&[&str], i32, &str); 4] = [
        (&["--grid", "sac.nope=1,2"], 1, "error: arm sac.nope=1: "),
        (&["--grid", "sac.alpha=0.1,abc"], 1, "error: arm sac.alpha=abc: "),
        (&["--grid", "sac.alpha="], 2, "--grid sac.alpha: an empty value"),
        (&["--grid", "sac.alpha=1", "--grid", "sac.alpha=2"], 1, "error: --grid sac.alpha: given twice"),
    ];
    for (grid, code, message) in cases {
        let mut args = vec!["sweep", config.to_str().unwrap(), "--run-dir", out.to_str().unwrap()];
        args.extend(grid);
        let o = launcher(&args);
        assert_eq!(o.status.code(), Some(code), "{grid:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(message), "{grid:?}: {err}");
        if code == 1 {
            assert_eq!(err.lines().count(), 1, "one line: {err}");
        }
        let key = grid[1].split('=').next().unwrap();
        assert!(err.contains(key.rsplit('.').next().unwrap()), "names the key: {err}");
        assert!(!out.exists(), "{grid:?}: nothing is created");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn ctrl_c_stops_every_run_and_the_same_command_resumes_them() {
    let root = integration_tests::scratch_dir("sweep-stop");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let out = root.join("out");
    let args = [
        "sweep",
        config.to_str().unwrap(),
        "--grid",
        "sac.tau=0.005,0.01",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--set",
        "train.epochs=300",
        "--set",
        "train.checkpoint_every=1",
        "--run-dir",
        out.to_str().unwrap(),
    ];
    let dirs = [out.join("sac.tau=0.005/seed2"), out.join("sac.tau=0.01/seed2")];
    let mut child = Command::new(integration_tests::binary("launcher"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dirs.iter().all(|d| integration_tests::epochs_written(d) >= 2) {
        assert!(start.elapsed() < Duration::from_secs(120), "runs did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    integration_tests::send_signal(child.id(), "INT");
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("error: the sweep was interrupted by SIGINT; each run stopped with its checkpoint"), "{err}");
    assert_eq!(err.matches(": stopped with its checkpoint").count(), 2, "{err}");
    assert!(integration_tests::processes_with(out.to_str().unwrap()).is_empty(), "no run outlives the sweep");
    let cut: Vec<usize> = dirs.iter().map(|d| integration_tests::epochs_written(d)).collect();
    for d in &dirs {
        assert_eq!(integration_tests::json_file(&d.join("summary.json"))["status"], "interrupted");
    }

    // The same command resumes both from their checkpoints and finishes them.
    let o = launcher(&args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches(": unfinished, resuming").count(), 2, "{err}");
    for (d, cut) in dirs.iter().zip(cut) {
        assert!(cut < 300, "stopped before its end");
        let epochs: Vec<u64> =
            integration_tests::metrics_without_time(d).iter().map(|m| m["epoch"].as_u64().unwrap()).collect();
        assert_eq!(epochs, (1..=300).collect::<Vec<_>>(), "{}: every epoch once", d.display());
        assert_eq!(integration_tests::json_file(&d.join("summary.json"))["status"], "finished");
        let log = std::fs::read_to_string(d.with_file_name("seed2.log")).unwrap();
        assert!(log.contains("resuming"), "{log}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}
