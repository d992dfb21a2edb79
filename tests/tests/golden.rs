//! Replays every Gymnasium fixture through `launcher env-replay` and requires every observation
//! element and reward to match to 1e-6 absolute, and every termination flag exactly.
//! Fixtures: scripts/gen_golden.py (Gymnasium 1.2.2, mujoco 3.17.0).

use integration_tests::{launcher, repo_root};
use serde_json::Value;

const TOLERANCE: f64 = 1e-6;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

/// Largest absolute difference; panics on a length mismatch.
fn max_diff(what: &str, got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "{what}: length");
    got.iter().zip(want).map(|(g, w)| (g - w).abs()).fold(0.0, f64::max)
}

#[test]
fn env_replay_matches_gymnasium() {
    let dir = repo_root().join("tests/fixtures/golden");
    let mut paths: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    paths.sort();
    assert_eq!(paths.len(), 15, "fixtures in {}", dir.display());
    let mut steps_checked = 0;
    for path in paths {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let fixture: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let out = launcher(&["env-replay", path.to_str().unwrap()]);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let lines: Vec<Value> =
            String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let expected = fixture["expected"].as_array().unwrap();
        assert_eq!(lines.len(), 1 + expected.len(), "{name}: number of lines");

        let d = max_diff(&name, &floats(&lines[0]["obs"]), &floats(&fixture["expected_obs0"]));
        assert!(d <= TOLERANCE, "{name}: initial obs differs by {d}");
        assert_eq!(lines[0].as_object().unwrap().len(), 1, "{name}: first line holds obs only");
        for (t, (got, want)) in lines[1..].iter().zip(expected).enumerate() {
            let d = max_diff(&name, &floats(&got["obs"]), &floats(&want["obs"]));
            assert!(d <= TOLERANCE, "{name} step {t}: obs differs by {d}");
            let d = (got["reward"].as_f64().unwrap() - want["reward"].as_f64().unwrap()).abs();
            assert!(d <= TOLERANCE, "{name} step {t}: reward differs by {d}");
            assert_eq!(got["terminated"], want["terminated"], "{name} step {t}: terminated");
        }
        steps_checked += expected.len();
    }
    // half_cheetah, ant, then hopper's seven (each ends in a fall).
    assert_eq!(steps_checked, 3 * 300 + 37 + 300 + 300 + 153 + 1 + 26 + 23 + 17 + 18 + 340 + 10 + 1);
}
