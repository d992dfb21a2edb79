//! Bad input to `launcher env-replay` gets one line on stderr naming the problem, exit code 1,
//! nothing on stdout, and no panic.

use std::path::PathBuf;

use integration_tests::launcher;

struct Scratch(PathBuf);

impl Scratch {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("env-replay-errors-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    fn file(&self, name: &str, text: &str) -> String {
        let path = self.0.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const ZEROS9: &str = "[0,0,0,0,0,0,0,0,0]";

fn cheetah_json(actions: &str) -> String {
    format!(r#"{{"env":"half_cheetah","qpos":{ZEROS9},"qvel":{ZEROS9},"actions":{actions}}}"#)
}

/// Runs the launcher and returns its single stderr line, checking the failure contract.
fn fails(args: &[&str]) -> String {
    let out = launcher(args);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}: wrote to stdout");
    assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr.trim_end().to_string()
}

#[test]
fn unknown_env() {
    let s = Scratch::new("env");
    let f = s.file("x.json", r#"{"env":"walker","qpos":[],"qvel":[],"actions":[]}"#);
    assert_eq!(
        fails(&["env-replay", &f]),
        format!(r#"error: {f}: unknown env "walker" (expected half_cheetah, ant or hopper)"#)
    );
}

#[test]
fn wrong_action_length() {
    let s = Scratch::new("len");
    let f = s.file("x.json", &cheetah_json("[[0,0,0,0,0,0],[0,0,0]]"));
    assert_eq!(fails(&["env-replay", &f]), format!("error: {f}: action 1 has 3 values, half_cheetah takes 6"));
}

#[test]
fn non_finite_actions() {
    let s = Scratch::new("nan");
    let f = s.file("nan.json", &cheetah_json("[[0,NaN,0,0,0,0]]"));
    assert_eq!(
        fails(&["env-replay", &f]),
        format!("error: {f}: NaN and Infinity are not numbers in JSON; every value must be finite")
    );
    let f = s.file("inf.json", &cheetah_json("[[0,0,0,0,0,1e999]]"));
    let err = fails(&["env-replay", &f]);
    assert!(err.starts_with(&format!("error: {f}: not a valid env-replay JSON: number out of range")), "{err}");
}

#[test]
fn wrong_state_length() {
    let s = Scratch::new("state");
    let f = s.file("x.json", r#"{"env":"ant","qpos":[0,0,0.5],"qvel":[],"actions":[]}"#);
    assert_eq!(fails(&["env-replay", &f]), format!("error: {f}: qpos has 3 values, ant has 15"));
}

#[test]
fn missing_or_malformed_json() {
    let s = Scratch::new("json");
    let missing = s.0.join("absent.json");
    let missing = missing.to_str().unwrap();
    assert_eq!(
        fails(&["env-replay", missing]),
        format!("error: {missing}: cannot read: No such file or directory (os error 2)")
    );
    let f = s.file("trunc.json", r#"{"env":"half_cheetah","qpos":[0,0"#);
    let err = fails(&["env-replay", &f]);
    assert!(err.starts_with(&format!("error: {f}: not a valid env-replay JSON: EOF while parsing")), "{err}");
    let f = s.file("noqvel.json", &format!(r#"{{"env":"half_cheetah","qpos":{ZEROS9},"actions":[]}}"#));
    let err = fails(&["env-replay", &f]);
    assert!(err.starts_with(&format!("error: {f}: not a valid env-replay JSON: missing field `qvel`")), "{err}");
}

#[test]
fn model_that_does_not_load() {
    let s = Scratch::new("model");
    let f = s.file("x.json", &cheetah_json("[]"));
    let xml = s.file("bad.xml", "<mujoco><worldbody><body");
    let err = fails(&["env-replay", "--model", &xml, &f]);
    assert!(err.starts_with(&format!("error: model {xml} did not load: ")), "{err}");
    let ant =
        s.file("ant.xml", &std::fs::read_to_string(integration_tests::repo_root().join("assets/ant.xml")).unwrap());
    let err = fails(&["env-replay", "--model", &ant, &f]);
    assert_eq!(
        err,
        format!("error: model {ant} does not look like half_cheetah: nq/nv/nu/nbody = 15/14/8/14, expected 9/9/6/8")
    );
}

#[test]
fn replay_stops_after_termination() {
    // The ant starts above its healthy range: the first step terminates and the rest are skipped.
    let s = Scratch::new("term");
    let qpos = "[0,0,1.5,1,0,0,0,0,1,0,-1,0,-1,0,1]";
    let f = s.file(
        "x.json",
        &format!(r#"{{"env":"ant","qpos":{qpos},"qvel":[0,0,0,0,0,0,0,0,0,0,0,0,0,0],"actions":[[0,0,0,0,0,0,0,0],[0,0,0,0,0,0,0,0]],"note":"ignored"}}"#),
    );
    let out = launcher(&["env-replay", &f]);
    assert!(out.status.success());
    let lines: Vec<serde_json::Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["obs"].as_array().unwrap().len(), 105);
    assert_eq!(lines[1]["terminated"], true);
    // Unhealthy: no healthy reward; at rest in the air, x velocity, control and contact costs are 0.
    assert_eq!(lines[1]["reward"], 0.0);
}

/// Finite but absurd input: a state beyond MuJoCo's 1e10 limit is refused before anything runs,
/// and one that MuJoCo finds unstable (and would silently reset) is an error at that step.
#[test]
fn absurd_states_are_refused_not_silently_reset() {
    let s = Scratch::new("absurd");
    let huge =
        r#"{"env":"half_cheetah","qpos":[1e30,0,0,0,0,0,0,0,0],"qvel":[0,0,0,0,0,0,0,0,0],"actions":[[0,0,0,0,0,0]]}"#;
    let f = s.file("huge.json", huge);
    assert_eq!(
        fails(&["env-replay", &f]),
        format!("error: {f}: qpos value 0 is 1e30, beyond MuJoCo's limit of 1e10 (it would reset the simulation)")
    );
    let fast = r#"{"env":"half_cheetah","qpos":[0,0,0,0,0,0,0,0,0],"qvel":[1e9,1e9,1e9,1e9,1e9,1e9,1e9,1e9,1e9],"actions":[[0,0,0,0,0,0]]}"#;
    let f = s.file("fast.json", fast);
    assert_eq!(
        fails(&["env-replay", &f]),
        format!("error: {f}: the simulation became unstable at step 1 (MuJoCo: bad qacc) and MuJoCo reset it")
    );
}
