//! Short learning tests: SAC on the HERF task stand+60 (hold the torso at 1 rad) with 128-wide
//! nets for 8000 env steps, in the thesis's form (v1, fixed α) and in CleanRL's (v2, learned α,
//! random warm-up, delayed policy). An untrained policy scores about 30-50 per 1000-step
//! validation episode (the maximum is 1000); a working learner passes 400 within this budget on
//! most seeds (measured 2026-12-14: v1 seeds 1, 2, 3 reached 529, 503, 513; v2 74, 705, 813 —
//! α starts at 1 and needs a few thousand updates to fall). Broken learning (a wrong gradient,
//! target, reward or data path) leaves every seed near the untrained score.

use integration_tests::launcher;
use serde_json::Value;

const CONFIG: &str = r#"
mode = "sac"
task = "stand+60"
[env]
kind = "half_cheetah"
[sac]
hidden = [128, 128]
alpha = 0.1
[train]
epochs = 8
eval_every = 2
eval_episodes = 1
checkpoint_every = 0
"#;

const V2: &str = r#"
form = "v2"
alpha = "auto"
policy_loss = "reparameterized"
q_nets = 2
components = 1
lr = 1e-3
policy_lr = 3e-4
policy_every = 2
reg = 0.0
random_steps = 1000
"#;

#[test]
fn sac_learns_to_stand() {
    learns_to_stand("v1", CONFIG);
}

#[test]
fn sac_v2_with_learned_alpha_learns_to_stand() {
    learns_to_stand("v2", &CONFIG.replace("alpha = 0.1\n", V2.trim_start()));
}

fn learns_to_stand(name: &str, config_text: &str) {
    let root = std::env::temp_dir().join(format!("learning-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let config = root.join("stand.toml");
    std::fs::write(&config, config_text).unwrap();
    let mut best = Vec::new();
    for seed in [1, 2, 3] {
        let dir = root.join(format!("seed{seed}"));
        let out = launcher(&[
            "run",
            config.to_str().unwrap(),
            "--inline",
            "--run-dir",
            dir.to_str().unwrap(),
            "--set",
            &format!("seed={seed}"),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let evals: Vec<f64> = std::fs::read_to_string(dir.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).unwrap()[common::metrics::EVAL_RETURN].as_f64())
            .collect();
        assert_eq!(evals.len(), 4);
        best.push(evals.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    }
    let learned = best.iter().filter(|&&b| b >= 400.0).count();
    assert!(learned >= 2, "{name}: best validation returns per seed: {best:?} (need >= 400 on 2 of 3)");
    std::fs::remove_dir_all(&root).unwrap();
}
