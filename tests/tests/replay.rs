//! `launcher replay`: an episode logged by a real distributed run (2 actor processes, 2 envs each)
//! is re-simulated from its logged reset state and actions and reproduces every logged
//! observation, reward and end flag exactly; a log whose structure is valid but whose content was
//! changed is caught at the changed step, with one line and exit code 1.

use common::logs::mcap_log::{McapLog, read_run};
use common::sim::env::{EnvKind, EnvSpec};
use integration_tests::{launcher, scratch_dir};

/// The tiny DIAYN run on ant, 2 actor processes of 2 envs each.
const ANT: [&str; 6] = [
    "env.kind=\"ant\"",
    "seed=8",
    "train.steps_per_epoch=400",
    "train.eval_max_steps=10",
    "train.envs_per_actor=2",
    "train.checkpoint_every=0",
];

fn one_line_failure(args: &[&str]) -> String {
    let r = launcher(args);
    assert_eq!(r.status.code(), Some(1), "{args:?}: {}", String::from_utf8_lossy(&r.stdout));
    let err = String::from_utf8_lossy(&r.stderr).into_owned();
    assert_eq!(err.lines().count(), 1, "{err}");
    err
}

#[test]
fn logged_episodes_are_reproduced_exactly_and_changed_ones_are_caught() {
    let root = scratch_dir("replay");
    let dir = integration_tests::tiny_run(&root, &["--actors", "2"], &ANT);
    let d = dir.to_str().unwrap();

    // Every env of both actors: its first episode, from its reset state.
    let log = read_run(&dir).unwrap();
    for (actor, env) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let steps = log.transitions.iter().filter(|l| (l.t.actor_id, l.t.env_index, l.t.episode_id) == (actor, env, 0));
        let steps = steps.count();
        assert!(steps > 0, "actor {actor} env {env}: no steps");
        let (a, e) = (actor.to_string(), env.to_string());
        let r = launcher(&["replay", d, "--actor", &a, "--env-index", &e, "--episode", "0"]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let text = String::from_utf8_lossy(&r.stdout);
        assert!(text.contains(&format!("episode 0 of actor {actor} env {env}: {steps} steps re-simulated")), "{text}");
        assert!(text.contains("reproduced exactly"), "{text}");
    }
    // The episode after its last (how many an env holds depends on how the two actors shared the
    // run's steps: under load one may log ten or more).
    let last = log.transitions.iter().filter(|l| (l.t.actor_id, l.t.env_index) == (1, 1)).map(|l| l.t.episode_id).max();
    let next = (last.unwrap() + 1).to_string();
    let err = one_line_failure(&["replay", d, "--actor", "1", "--env-index", "1", "--episode", &next]);
    assert!(
        err.contains(&format!("no episode {next} of actor 1 env 1: it holds episodes 0-{}", last.unwrap())),
        "{err}"
    );

    // Ant episodes end when the torso leaves its healthy heights: the end flags are checked too.
    assert!(log.transitions.iter().any(|l| l.t.terminated != 0), "no episode terminated");

    // The same log written again with one observation changed in the middle of actor 1's env 0's
    // first episode: a valid file whose content no longer matches the physics.
    let length = log.transitions.iter().filter(|l| (l.t.actor_id, l.t.env_index, l.t.episode_id) == (1, 0, 0)).count();
    let changed = length as u32 / 2;
    let tampered = root.join("tampered.mcap");
    let mut writer = McapLog::create(&tampered, 0, &EnvSpec::new(EnvKind::Ant)).unwrap();
    for l in &log.transitions {
        let mut t = l.t;
        if (t.actor_id, t.env_index, t.episode_id, t.step) == (1, 0, 0, changed) {
            t.next_obs[3] += 0.001;
        }
        writer.transition(&t, l.learner_version);
    }
    writer.sync().unwrap();
    writer.finish().unwrap();
    let t = tampered.to_str().unwrap();
    let err = one_line_failure(&["replay", t, "--actor", "1", "--episode", "0"]);
    let want = format!("episode 0 of actor 1 env 0 is not reproduced: at step {changed}, next_obs[3] is");
    assert!(err.contains(&want), "{err}");
    // Other episodes of the same file are untouched.
    assert!(launcher(&["replay", t, "--actor", "0", "--episode", "0"]).status.success());

    // A log whose env names a model file does not make replay open it: that takes --model-path.
    let model = integration_tests::repo_root().join("assets/ant.xml");
    let named = root.join("named-model.mcap");
    let spec = EnvSpec { model_path: Some(model.clone()), ..EnvSpec::new(EnvKind::Ant) };
    let mut writer = McapLog::create(&named, 0, &spec).unwrap();
    for l in &log.transitions {
        writer.transition(&l.t, l.learner_version);
    }
    writer.sync().unwrap();
    writer.finish().unwrap();
    let n = named.to_str().unwrap();
    let err = one_line_failure(&["replay", n, "--episode", "0"]);
    let m = model.display();
    assert_eq!(
        err,
        format!("error: {n}: its env was simulated with the model file {m}; pass --model-path {m} to replay with it\n")
    );
    let r = launcher(&["replay", n, "--episode", "0", "--model-path", model.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("reproduced exactly"));

    // Drawn: a GIF of the replayed episode.
    let gif = root.join("episode.gif");
    let r = launcher(&[
        "replay",
        d,
        "--episode",
        "0",
        "--out",
        gif.to_str().unwrap(),
        "--size",
        "48x32",
        "--gif-every",
        "10",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let mut decoder = gif::DecodeOptions::new().read_info(std::fs::File::open(&gif).unwrap()).unwrap();
    let mut frames = 0;
    while let Some(f) = decoder.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (48, 32));
        frames += 1;
    }
    let steps = log.transitions.iter().filter(|l| (l.t.actor_id, l.t.env_index, l.t.episode_id) == (0, 0, 0)).count();
    assert_eq!(frames, steps / 10 + 1, "the reset state and every 10th step");
    std::fs::remove_dir_all(&root).unwrap();
}
