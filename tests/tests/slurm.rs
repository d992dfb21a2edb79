//! `launcher pipeline --executor slurm` against a real one-node Slurm cluster started by the
//! project's own script (scripts/slurm-local.sh; needs root, as CI runs): the jobs produce the
//! same stages — the same metrics, inline stages being deterministic — as a local `--jobs 1` run,
//! `--status` follows them, and rerunning submits nothing once everything is done.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use integration_tests::{TINY_PIPELINE, launcher, repo_root};

fn slurm_local(action: &str) {
    let out = Command::new("bash").arg(repo_root().join("scripts/slurm-local.sh")).arg(action).output().unwrap();
    assert!(
        out.status.success(),
        "Slurm did not {action} (scripts/slurm-local.sh {action}): {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn status(config: &Path, dir: &Path) -> Vec<String> {
    let out = launcher(&["pipeline", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--status"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).lines().map(str::to_string).collect()
}

/// Waits until the `count` stages whose `--status` rows start with `prefix` are done and the report
/// job has written the report; fails on a failed stage or after 10 min.
fn wait_until_done(config: &Path, dir: &Path, prefix: &str, count: usize) {
    let start = Instant::now();
    loop {
        let rows: Vec<String> = status(config, dir).into_iter().filter(|r| r.starts_with(prefix)).collect();
        assert_eq!(rows.len(), count, "{rows:?}");
        if rows.iter().all(|r| r.contains(": done [job ")) && dir.join("report.md").exists() {
            return;
        }
        let failed: Vec<&String> = rows.iter().filter(|r| r.contains("failed") || r.contains("ended")).collect();
        assert!(failed.is_empty(), "{failed:?}");
        assert!(start.elapsed() < Duration::from_secs(600), "not done in 10 min: {rows:?}");
        std::thread::sleep(Duration::from_secs(2));
    }
}

#[test]
fn a_pipeline_on_slurm_matches_a_local_run() {
    slurm_local("start");
    let root = integration_tests::scratch_dir("slurm-test");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_PIPELINE).unwrap();
    let (cluster, local) = (root.join("cluster"), root.join("local"));
    let args = |config: &Path, dir: &Path, extra: &[&str]| {
        let mut a =
            vec!["pipeline".to_string(), config.display().to_string(), "--run-dir".into(), dir.display().to_string()];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |a: Vec<String>| {
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        let out = launcher(&refs);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{stderr}");
        stderr
    };
    let stderr = run(args(&config, &cluster, &["--executor", "slurm"]));
    assert!(stderr.contains("pipeline: submitted 10 job(s): seed5/diayn ("), "{stderr}");
    wait_until_done(&config, &cluster, "seed5/", 10);
    // Every stage's log is in its directory; nothing is left to submit.
    assert!(std::fs::read_dir(cluster.join("seed5/diayn")).unwrap().any(|e| {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        n.starts_with("slurm-") && n.ends_with(".log")
    }));
    let stderr = run(args(&config, &cluster, &["--executor", "slurm"]));
    assert!(stderr.contains("pipeline: submitted 0 job(s); 10 stage(s) already done, 0 still queued"), "{stderr}");

    run(args(&config, &local, &["--jobs", "1"]));
    for stage in ["diayn", "distill", "retrain", "curriculum", "distilled", "finetune_retrain", "herf_random"] {
        let (a, b) = (cluster.join("seed5").join(stage), local.join("seed5").join(stage));
        assert_eq!(integration_tests::metrics_without_time(&a), integration_tests::metrics_without_time(&b), "{stage}");
    }
    let csv = |d: &Path| std::fs::read_to_string(d.join("seed5/profile/profile.csv")).unwrap();
    assert_eq!(csv(&cluster), csv(&local));

    // HERF's tasks trained apart: a job per task, their mean a job that waits for all 25.
    let apart = root.join("apart.toml");
    let text = TINY_PIPELINE.replace("herf_agents = [\"distilled\", \"random\"]", "herf_agents = [\"random\"]");
    std::fs::write(&apart, text.replace("[pipeline]\n", "[pipeline]\nherf_training = \"apart\"\n")).unwrap();
    let (cluster, local) = (root.join("apart-cluster"), root.join("apart-local"));
    let stderr = run(args(&apart, &cluster, &["--executor", "slurm", "--only", "herf_random"]));
    assert!(stderr.contains("pipeline: submitted 26 job(s): seed5/herf_random/run+8 ("), "{stderr}");
    wait_until_done(&apart, &cluster, "seed5/herf_random", 26);
    run(args(&apart, &local, &["--jobs", "1", "--only", "herf_random"]));
    for stage in ["herf_random", "herf_random/run+8", "herf_random/hop-60"] {
        let (a, b) = (cluster.join("seed5").join(stage), local.join("seed5").join(stage));
        assert_eq!(integration_tests::metrics_without_time(&a), integration_tests::metrics_without_time(&b), "{stage}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// `launcher sweep --executor slurm`: a 2 × 2 grid × 2 seeds as 8 sbatch jobs and a report job;
/// `--status` follows them; each run's metrics equal a local sweep's (inline runs are
/// deterministic); rerunning submits nothing.
#[test]
fn a_sweep_on_slurm_matches_a_local_sweep() {
    slurm_local("start");
    let root = integration_tests::scratch_dir("slurm-sweep");
    let config = root.join("tiny.toml");
    std::fs::write(&config, integration_tests::TINY_DIAYN).unwrap();
    let (cluster, local) = (root.join("cluster"), root.join("local"));
    let args = |dir: &Path, extra: &[&str]| -> (bool, String, String) {
        let mut a =
            vec!["sweep", config.to_str().unwrap(), "--grid", "sac.alpha=0.05,0.2", "--grid", "sac.tau=0.005,0.01"];
        a.extend(["--seeds", "0,1", "--run-dir", dir.to_str().unwrap()]);
        a.extend(extra);
        let out = launcher(&a);
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        (out.status.success(), text(&out.stdout), text(&out.stderr))
    };
    let (ok, _, err) = args(&cluster, &["--executor", "slurm"]);
    assert!(ok && err.contains("sweep: submitted 8 job(s); 0 run(s) already finished, 0 still queued"), "{err}");
    let start = Instant::now();
    loop {
        let (ok, rows, err) = args(&cluster, &["--status"]);
        assert!(ok, "{err}");
        let rows: Vec<&str> = rows.lines().collect();
        assert_eq!(rows.len(), 8, "{rows:?}");
        if rows.iter().all(|r| r.contains(": finished [job ")) && cluster.join("report.md").exists() {
            break;
        }
        assert!(!rows.iter().any(|r| r.contains("failed") || r.contains("ended")), "{rows:?}");
        assert!(start.elapsed() < Duration::from_secs(300), "not done in 5 min: {rows:?}");
        std::thread::sleep(Duration::from_secs(1));
    }
    let (ok, _, err) = args(&cluster, &["--executor", "slurm"]);
    assert!(ok && err.contains("sweep: submitted 0 job(s); 8 run(s) already finished, 0 still queued"), "{err}");

    let (ok, _, err) = args(&local, &["--jobs", "2"]);
    assert!(ok, "{err}");
    for arm in ["sac.alpha=0.05,sac.tau=0.005", "sac.alpha=0.2,sac.tau=0.01"] {
        for seed in ["seed0", "seed1"] {
            let (a, b) = (cluster.join(arm).join(seed), local.join(arm).join(seed));
            assert_eq!(
                integration_tests::metrics_without_time(&a),
                integration_tests::metrics_without_time(&b),
                "{arm}"
            );
        }
    }
    // The report job wrote the same table as the local sweep (wall-clock aside).
    let table = |d: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("report.md")).unwrap();
        text.lines()
            .filter(|l| l.starts_with("| sac."))
            .map(|l| l.rsplitn(3, '|').nth(2).unwrap().to_string())
            .collect()
    };
    assert_eq!(table(&cluster), table(&local));
    std::fs::remove_dir_all(&root).unwrap();
}
