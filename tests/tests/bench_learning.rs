//! `launcher bench-learning`: seeds run as real `launcher run` processes, a peer's CSVs taken in,
//! the table and curves written; finished seeds reused, an unfinished one refused.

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

#[test]
fn runs_seeds_beside_a_peer_and_reuses_finished_ones() {
    let root = std::env::temp_dir().join(format!("bench-learning-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY).unwrap();
    let peer: Vec<String> = (1..=2)
        .map(|s| {
            let p = root.join(format!("peer{s}.csv"));
            std::fs::write(&p, "step,episodic_return,seconds\n1000,-100,2.0\n2000,-50,4.0\n").unwrap();
            p.to_str().unwrap().to_string()
        })
        .collect();
    let out = root.join("bench");
    let args = |seeds: &str| -> Vec<String> {
        let mut a: Vec<String> = ["bench-learning", config.to_str().unwrap(), "--out", out.to_str().unwrap()]
            .map(String::from)
            .to_vec();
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
    assert!(rows[0].starts_with("| peer (peer) | 1,2 | -100 / -100 / -50 | -75 (-75..-75) | 1.00× | 0.1 | 500 |"), "{}", rows[0]);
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

    // A run directory without a summary (a killed run) is refused, not overwritten.
    std::fs::create_dir_all(out.join("runs/tiny/seed3")).unwrap();
    let mut a = args("3");
    a.truncate(a.len() - 2);
    let refused = run(&a);
    assert_eq!(refused.status.code(), Some(1));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.trim_end().ends_with("runs/tiny/seed3: an unfinished run; remove it to run seed 3 again"), "{err}");
    std::fs::remove_dir_all(&root).unwrap();
}
