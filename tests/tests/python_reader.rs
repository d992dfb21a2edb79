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
