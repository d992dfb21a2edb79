//! A setting given twice, or given where the command sets it from another flag, is refused in one
//! line naming both, before anything is created: in every command that takes lists or `--set`.

use integration_tests::{TINY_DIAYN, TINY_PIPELINE, launcher, scratch_dir};

/// Runs `launcher ARGS` and checks it refused in exactly the line `want` and created no `dir`.
fn refused(args: &[&str], dir: &std::path::Path, want: &str) {
    let out = launcher(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    assert_eq!(stderr, format!("error: {want}\n"), "{args:?}");
    assert!(!dir.exists(), "{args:?}: {} created", dir.display());
}

#[test]
fn lists_and_overrides_given_twice_are_refused() {
    let root = scratch_dir("given-twice");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let pipeline = root.join("pipeline.toml");
    std::fs::write(&pipeline, TINY_PIPELINE).unwrap();
    let (c, p) = (config.to_str().unwrap(), pipeline.to_str().unwrap());
    let dir = root.join("out");
    let d = dir.to_str().unwrap();
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["run", c, "--run-dir", d, "--inline", "--set", "seed=1", "--set", " seed=2"],
            "--set seed=1 and --set  seed=2: the key seed is given twice".into(),
        ),
        (
            vec!["sweep", c, "--grid", "sac.alpha=0.1,0.2", "--seeds", "0,0", "--run-dir", d],
            "--seeds: 0 is given twice".into(),
        ),
        (
            vec!["sweep", c, "--grid", "sac.alpha=0.1,0.1", "--run-dir", d],
            "--grid sac.alpha: 0.1 is given twice".into(),
        ),
        (
            vec!["sweep", c, "--grid", "sac.alpha=0.1,0.2", "--set", "seed=3", "--run-dir", d],
            "--set seed=3: seed is set by --seeds; give it there, not both".into(),
        ),
        (
            vec!["sweep", c, "--grid", "sac.alpha=0.1,0.2", "--set", "sac.alpha=0.3", "--run-dir", d],
            "--set sac.alpha=0.3: sac.alpha is set by --grid; give it there, not both".into(),
        ),
        (vec!["bench-learning", c, "--out", d, "--seeds", "1,2,1"], "--seeds: 1 is given twice".into()),
        (
            vec!["bench-learning", c, "--out", d, "--set", "seed=4"],
            "--set seed=4: seed is set by --seeds; give it there, not both".into(),
        ),
        (
            vec!["bench-learning", c, "--out", d, "--steps", "200", "--set", "train.epochs=9"],
            "--set train.epochs=9: train.epochs is set by --steps; give it there, not both".into(),
        ),
        (vec!["pipeline", p, "--run-dir", d, "--seeds", "5,5"], "--seeds: 5 is given twice".into()),
        (vec!["pipeline", p, "--run-dir", d, "--only", "diayn,diayn"], "--only: diayn is given twice".into()),
        (vec!["report", p, "--run-dir", d, "--seeds", "5,6,5"], "--seeds: 5 is given twice".into()),
        (vec!["plot", c, c, "--out", d], format!("the run directories: {c} is given twice")),
        (
            vec!["plot", c, "--metric", "eval/return", "--metric", "eval/return", "--out", d],
            "--metric: eval/return is given twice".into(),
        ),
    ];
    for (args, want) in cases {
        refused(&args, &dir, &want);
    }
    // A pipeline config's own lists and per-stage overrides.
    for (from, to, want) in [
        ("seeds = [5]", "seeds = [5, 5]", "pipeline.seeds: 5 is given twice"),
        (
            "herf_agents = [\"distilled\", \"random\"]",
            "herf_agents = [\"random\", \"random\"]",
            "pipeline.herf_agents: random is given twice",
        ),
        (
            "[pipeline.epochs]",
            "[pipeline.set]\nretrain = [\"seed=3\"]\n[pipeline.epochs]",
            "pipeline.set.retrain: --set seed=3: seed is set by pipeline.seeds (or --seeds); give it there, not both",
        ),
        (
            "[pipeline.epochs]",
            "[pipeline.set]\ndistill = [\"train.epochs=7\"]\n[pipeline.epochs]",
            "pipeline.set.distill: --set train.epochs=7: train.epochs is set by pipeline.epochs; give it there, not both",
        ),
    ] {
        assert!(TINY_PIPELINE.contains(from), "{from}");
        std::fs::write(&pipeline, TINY_PIPELINE.replacen(from, to, 1)).unwrap();
        refused(&["pipeline", p, "--run-dir", d], &dir, &format!("{p}: {want}"));
    }
}
