//! A checkpoint whose structure is valid (its CRC matches) but whose actor loop state or pending
//! transitions are damaged: the resume is refused in one line naming what is wrong, before any
//! actor starts — no panic, no actor failing its restarts, no silent use of the damage.

use std::path::Path;

use common::checkpoint::Checkpoint;
use integration_tests::launcher;
use serde_json::{Value, json};

const RUN: &str = concat!(
    "mode = \"diayn\"\nseed = 3\n",
    integration_tests::small_diayn_nets!(),
    r#"[train]
epochs = 4
steps_per_epoch = 200
eval_every = 4
eval_max_steps = 20
checkpoint_every = 2
"#
);

/// A finished inline run's epoch-2 checkpoint (the one before the last, with its actor loop)
/// made the newest of a copy of the run, to resume from.
fn cut_run(root: &Path) -> (String, std::path::PathBuf) {
    let config = root.join("config.toml");
    std::fs::write(&config, RUN).unwrap();
    let (config, done) = (config.to_str().unwrap().to_string(), root.join("done"));
    let out = launcher(&["run", &config, "--inline", "--run-dir", done.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    (config, done)
}

/// `done` copied to `dir` as it was at epoch 2, with `damage` applied to that checkpoint's run state.
fn damaged_copy(done: &Path, dir: &Path, damage: impl Fn(&mut Value)) {
    std::fs::create_dir_all(dir).unwrap();
    for entry in std::fs::read_dir(done).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
    }
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    let mut c = Checkpoint::read(&dir.join("checkpoint.1.ckpt")).unwrap();
    assert_eq!(c.meta["counters"]["epochs"], 2, "the checkpoint before the last is epoch 2's");
    damage(c.meta.get_mut("run").unwrap());
    std::fs::remove_file(dir.join("checkpoint.1.ckpt")).unwrap();
    c.write(&dir.join("checkpoint.ckpt")).unwrap();
}

/// What a case does to the run state.
type Damage = Box<dyn Fn(&mut Value)>;

fn resume(config: &str, dir: &Path) -> (Option<i32>, String) {
    let out = launcher(&["run", config, "--inline", "--run-dir", dir.to_str().unwrap()]);
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Each damage (a skill the run does not have, an observation or MuJoCo state of the wrong size, a
/// qpos past MuJoCo's limit, another number of actor loops) is one line naming it.
#[test]
fn a_damaged_actor_state_is_refused_in_one_line() {
    let root = integration_tests::scratch_dir("damaged-state");
    let (config, done) = cut_run(&root);
    // Undamaged, the copy resumes at epoch 2 and ends where the run ended.
    let intact = root.join("intact");
    damaged_copy(&done, &intact, |_| {});
    let (code, stderr) = resume(&config, &intact);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("at epoch 2 (400 transitions)"), "{stderr}");
    assert_eq!(integration_tests::metrics_without_time(&intact), integration_tests::metrics_without_time(&done));

    let cases: [(&str, Damage, &str); 5] = [
        (
            "skill",
            Box::new(|r: &mut Value| r["actors"][0]["slots"][0]["skill"] = json!(1_000_000)),
            "actor 0's loop: env 0: skill 1000000 is not one of the run's 5 skills",
        ),
        (
            "observation",
            Box::new(|r: &mut Value| r["actors"][0]["slots"][0]["obs"] = json!([0.0, 1.0])),
            "actor 0's loop: env 0: observation of 2 values, the env has 17",
        ),
        (
            "mujoco state",
            Box::new(|r: &mut Value| r["actors"][0]["slots"][0]["env"]["mujoco"] = json!(vec![0.0; 5])),
            "actor 0's loop: env 0: state has 5 values, half_cheetah has 91",
        ),
        (
            "unstable state",
            Box::new(|r: &mut Value| r["actors"][0]["slots"][0]["env"]["mujoco"][3] = json!(1e300)),
            "actor 0's loop: env 0: state value 3 is 1e300, beyond MuJoCo's limit of 1e10 (it would reset the simulation)",
        ),
        (
            "actor count",
            Box::new(move |r: &mut Value| {
                let a = r["actors"][0].clone();
                r["actors"] = json!([a.clone(), a]);
            }),
            "holds 2 actor loop(s) for a run of 1 actor process(es) (a damaged file?)",
        ),
    ];
    for (name, damage, why) in cases {
        let dir = root.join(name.replace(' ', "_"));
        damaged_copy(&done, &dir, damage);
        let (code, stderr) = resume(&config, &dir);
        assert_eq!(code, Some(1), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        assert_eq!(
            stderr.lines().last().unwrap(),
            format!("error: {}: run state: {why}", dir.join("checkpoint.ckpt").display()),
            "{name}"
        );
    }
    std::fs::remove_dir_all(&root).unwrap();
}
