//! python/clad_checkpoint.py, the numpy reader of our checkpoints: a trained policy's deterministic
//! action computed in Python equals `launcher act`'s on the same observations and skills (to f32
//! rounding: numpy and faer sum in different orders); metrics.jsonl reads back; a damaged file is
//! refused by its CRC.

use std::process::Command;

use integration_tests::{launcher, repo_root, scratch_dir};
use serde_json::Value;

const SCRIPT: &str = r#"
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import clad_checkpoint as cc
ckpt = cc.read(sys.argv[2])
policy = cc.Policy.of(ckpt)
obs = [json.loads(o) for o in sys.argv[4:]]
actions = [[policy.act(np.array(o, dtype=np.float32), skill=z).tolist() for z in range(policy.num_skills or 1)] for o in obs]
try:
    raw = bytearray(open(sys.argv[2], "rb").read())
    raw[len(raw) // 2] ^= 0x10
    open(sys.argv[2] + ".bad", "wb").write(raw)
    cc.read(sys.argv[2] + ".bad")
    damaged = "read"
except cc.CheckpointError as e:
    damaged = str(e)
print(json.dumps({"actions": actions, "epochs": len(cc.read_metrics(sys.argv[3])), "damaged": damaged,
                  "mode": ckpt.config["mode"], "tensors": sorted(ckpt.tensors)[:3]}))
"#;

#[test]
fn the_python_reader_computes_our_actions() {
    let root = scratch_dir("python-reader");
    let dir = integration_tests::tiny_run(&root, &["--inline"], &[]);
    let ckpt = dir.join("checkpoint.ckpt");
    let observations: Vec<Vec<f64>> =
        (0..3).map(|k| (0..17).map(|i| ((i * 7 + k * 3) % 11) as f64 / 5.0 - 1.0).collect()).collect();
    let obs_json: Vec<String> = observations.iter().map(|o| serde_json::to_string(o).unwrap()).collect();
    let python = repo_root().join("python");
    let mut cmd = Command::new("python3");
    cmd.args(["-c", SCRIPT, python.to_str().unwrap(), ckpt.to_str().unwrap(), dir.to_str().unwrap()]);
    let out = cmd.args(&obs_json).output().expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let py: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((py["epochs"].as_u64(), py["mode"].as_str()), (Some(2), Some("diayn")));
    assert_eq!(py["damaged"], format!("{}.bad: truncated or corrupt: checksum mismatch", ckpt.display()));
    for (o, per_skill) in observations.iter().zip(py["actions"].as_array().unwrap()) {
        assert_eq!(per_skill.as_array().unwrap().len(), 4, "one action per skill");
        for (z, theirs) in per_skill.as_array().unwrap().iter().enumerate() {
            let obs: Vec<String> = o.iter().map(f64::to_string).collect();
            let obs = format!("--obs={}", obs.join(","));
            let ours = launcher(&["act", ckpt.to_str().unwrap(), &obs, "--skill", &z.to_string()]);
            assert!(ours.status.success(), "{}", String::from_utf8_lossy(&ours.stderr));
            let ours: Value = serde_json::from_slice(&ours.stdout).unwrap();
            let (a, b) = (ours["action"].as_array().unwrap(), theirs.as_array().unwrap());
            assert_eq!(a.len(), 6);
            for (x, y) in a.iter().zip(b) {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!((x - y).abs() < 1e-5, "skill {z}: ours {x}, Python {y}");
            }
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}

const DISC_SCRIPT: &str = r#"
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import clad_checkpoint as cc
obs = json.loads(sys.argv[3])
if sys.argv[4] == "disc":
    disc = cc.Discriminator.of(cc.read(sys.argv[2]))
    print(json.dumps({"log_q": disc.log_probs(np.array(obs, dtype=np.float32)).tolist(), "skill": disc.skill(obs)}))
else:
    policy = cc.Policy.of(cc.read(sys.argv[2]))
    print(json.dumps({"action": policy.act(np.array(obs, dtype=np.float32), skill=1).tolist()}))
"#;

/// What the Python reader computes from `checkpoint` on `obs` ("disc": log q(z|s) and the most
/// probable skill; "policy": skill 1's action) beside `launcher discriminate` / `launcher act`.
fn python_and_ours(checkpoint: &std::path::Path, obs: &[f64], what: &str) -> (Value, Value) {
    let obs_json = serde_json::to_string(obs).unwrap();
    let python = repo_root().join("python");
    let out = Command::new("python3")
        .args(["-c", DISC_SCRIPT, python.to_str().unwrap(), checkpoint.to_str().unwrap(), &obs_json, what])
        .output()
        .expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let obs: Vec<String> = obs.iter().map(f64::to_string).collect();
    let obs = format!("--obs={}", obs.join(","));
    let ours = match what {
        "disc" => launcher(&["discriminate", checkpoint.to_str().unwrap(), &obs]),
        _ => launcher(&["act", checkpoint.to_str().unwrap(), &obs, "--skill", "1"]),
    };
    assert!(ours.status.success(), "{}", String::from_utf8_lossy(&ours.stderr));
    (serde_json::from_slice(&out.stdout).unwrap(), serde_json::from_slice(&ours.stdout).unwrap())
}

fn assert_close(ours: &Value, theirs: &Value, len: usize, tolerance: f64) {
    let (a, b) = (ours.as_array().unwrap(), theirs.as_array().unwrap());
    assert_eq!((a.len(), b.len()), (len, len));
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        assert!((x - y).abs() < tolerance, "ours {x}, Python {y}");
    }
}

#[test]
fn the_python_reader_computes_our_discriminators_and_a_hopper_policy() {
    let obs = |n: usize, k: usize| -> Vec<f64> { (0..n).map(|i| ((i * 7 + k * 3) % 11) as f64 / 5.0 - 1.0).collect() };
    let ant = repo_root().join("docs/evidence/full_budget_ant/seed0");
    let root = scratch_dir("python-reader-disc");
    for env in ["half_cheetah", "hopper"] {
        std::fs::create_dir_all(root.join(env)).unwrap();
    }
    let tiny = integration_tests::tiny_run(&root.join("half_cheetah"), &["--inline"], &[]);
    // A DIAYN run's own discriminator (4 skills, 17 observations), the Ant chain's (50 skills on
    // Ant-v1's 111 observations, 2×300) and its 20-wide distilled student's file.
    for (checkpoint, obs_dim, skills) in [
        (tiny.join("checkpoint.ckpt"), 17, 4),
        (ant.join("diayn/checkpoint.ckpt"), 111, 50),
        (ant.join("distill/student_w20.ckpt"), 111, 50),
    ] {
        for k in 0..2 {
            let (py, ours) = python_and_ours(&checkpoint, &obs(obs_dim, k), "disc");
            assert_close(&ours["log_q"], &py["log_q"], skills, 1e-4);
            assert_eq!(ours["skill"], py["skill"], "{}", checkpoint.display());
        }
    }
    let hopper = integration_tests::tiny_run(&root.join("hopper"), &["--inline"], &["env.kind=hopper"]);
    let (py, ours) = python_and_ours(&hopper.join("checkpoint.ckpt"), &obs(11, 0), "policy");
    assert_close(&ours["action"], &py["action"], 3, 1e-5);
    // A checkpoint without a trained discriminator is refused by both, in one line.
    let (ours, py) = (
        launcher(&["discriminate", "--obs=1", ant.join("distill/summary.json").to_str().unwrap()]),
        Command::new("python3")
            .args(["-c", DISC_SCRIPT, repo_root().join("python").to_str().unwrap()])
            .args([ant.join("distill/summary.json").to_str().unwrap(), "[1]", "disc"])
            .output()
            .unwrap(),
    );
    assert_eq!(ours.status.code(), Some(1));
    assert!(!py.status.success());
    std::fs::remove_dir_all(&root).unwrap();
}

/// A number that is not finite, or beyond f32's range where the nets compute, is refused in one
/// line by every command that feeds a user's observation to a net (before, `act --obs nan,…`
/// printed a finite action: the ReLU turned the NaN into 0, where the Python reader gives NaN).
#[test]
fn non_finite_observations_are_refused() {
    let ant = repo_root().join("docs/evidence/full_budget_ant/seed0/diayn/checkpoint.ckpt");
    let ckpt = ant.to_str().unwrap();
    for command in ["act", "discriminate"] {
        for (value, shown) in
            [("nan", "NaN"), ("inf", "inf"), ("-inf", "-inf"), ("1e39", "1000000000000000000000000000000000000000")]
        {
            let obs = format!("--obs=0,{value},0");
            let out = launcher(&[command, ckpt, &obs]);
            assert_eq!(out.status.code(), Some(2), "{command} {value}");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                stderr.lines().next().unwrap(),
                format!(
                    "error: invalid value '{value}' for '--obs <OBS>': \"{value}\": {shown} is not a finite number within f32's range"
                ),
                "{command}"
            );
            assert!(out.stdout.is_empty());
        }
    }
}

/// Every command that reads a checkpoint reads it once, and only as a regular file: a FIFO (a
/// checkpoint streamed once) is refused in one line, where `act` read it, then opened it again
/// and waited for a second stream forever.
#[test]
fn a_checkpoint_that_is_a_fifo_is_refused_not_waited_on() {
    let root = integration_tests::scratch_dir("fifo-checkpoint");
    let fifo = root.join("checkpoint.ckpt");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let f = fifo.to_str().unwrap();
    let obs = vec!["0"; 27].join(",");
    let obs = format!("--obs={obs}");
    let out_dir = root.join("out");
    let commands: [&[&str]; 5] = [
        &["act", f, &obs],
        &["discriminate", f, &obs],
        &["evaluate", f],
        &["render", f, "--out", out_dir.to_str().unwrap()],
        &["inspect", f],
    ];
    integration_tests::binary("launcher"); // built before the clock starts
    for args in commands {
        let start = std::time::Instant::now();
        let out = launcher(args);
        assert!(start.elapsed() < std::time::Duration::from_secs(30), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.ends_with("is a FIFO; refusing to read it\n"), "{args:?}: {stderr}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}
