//! `launcher evaluate`: a checkpoint's agent validated without training — with the run's own
//! settings it gives exactly the run's last validation (on its discriminator, or without one on
//! its task); other deterministic actions and episode counts on request; one-line errors for what
//! it cannot score.

use integration_tests::{last_metrics, launcher, scratch_dir, tiny_run};
use serde_json::{Value, json};

fn evaluate(args: &[&str]) -> Result<Value, String> {
    let mut cmd = vec!["evaluate"];
    cmd.extend(args);
    let out = launcher(&cmd);
    if out.status.success() {
        Ok(serde_json::from_slice(&out.stdout).unwrap())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

#[test]
fn a_checkpoint_evaluated_with_the_runs_settings_gives_its_last_metrics() {
    let root = scratch_dir("evaluate");
    let run = tiny_run(&root, &["--inline"], &[]);
    let last = last_metrics(&run);
    let dir = run.to_str().unwrap();

    let e = evaluate(&[dir]).unwrap();
    assert_eq!(e["epoch"], last["epoch"]);
    assert_eq!(e["eval_action"], "argmax_q");
    assert_eq!(e["return"], last[common::metrics::EVAL_RETURN]);
    assert_eq!(e["disc_accuracy"], last[common::metrics::EVAL_DISC_ACCURACY]);
    assert_eq!(e["per_skill"]["return"], last[common::metrics::EVAL_DISC_RETURN_PER_SKILL]);
    assert_eq!(e["per_skill"]["env_return"], last[common::metrics::EVAL_ENV_RETURN_PER_SKILL]);
    assert_eq!(e["discriminator"], run.join("checkpoint.ckpt").to_str().unwrap(), "a DIAYN run's own");
    // half_cheetah never terminates: every episode lives the run's 20 validation steps.
    assert_eq!(e["steps_lived"], 20.0);
    assert_eq!(e["per_skill"]["steps_lived"], serde_json::json!([20.0, 20.0, 20.0, 20.0]));

    // Another deterministic action, more episodes, shorter episodes, another seed.
    let other =
        evaluate(&[dir, "--eval-action", "heaviest", "--episodes", "2", "--steps", "10", "--seed", "7"]).unwrap();
    assert_eq!((other["eval_action"].as_str(), other["episodes_per_skill"].as_u64()), (Some("heaviest"), Some(2)));
    assert_eq!((other["steps"].as_u64(), other["seed"].as_u64()), (Some(10), Some(7)));
    assert_eq!(other["per_skill"]["return"].as_array().unwrap().len(), 4, "the tiny run's 4 skills");
    let twice =
        evaluate(&[dir, "--eval-action", "heaviest", "--episodes", "2", "--steps", "10", "--seed", "7"]).unwrap();
    assert_eq!(other, twice, "seeded");

    // The policy sampled as in training: seeded, and not the deterministic rollouts.
    let sampled = evaluate(&[dir, "--eval-action", "sample"]).unwrap();
    assert_eq!(sampled, evaluate(&[dir, "--eval-action", "sample"]).unwrap(), "seeded");
    assert_eq!(sampled["eval_action"], "sample");
    assert_ne!(sampled["return"], e["return"]);

    // Scored on a given discriminator: the same file named explicitly gives the same numbers.
    let ckpt = run.join("checkpoint.ckpt");
    let named = evaluate(&[dir, "--discriminator", ckpt.to_str().unwrap()]).unwrap();
    assert_eq!(named["return"], e["return"]);

    let err = evaluate(&[dir, "--eval-action", "best"]).unwrap_err();
    assert!(err.contains("\"best\" is not argmax_q, heaviest or sample"), "{err}");
    let missing = root.join("nothing");
    let err = evaluate(&[missing.to_str().unwrap()]).unwrap_err();
    assert!(err.contains("no checkpoint") && err.lines().count() == 1, "{err}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn an_agent_without_a_discriminator_is_scored_as_its_run_validates_it() {
    use common::metrics::{EVAL_ENV_RETURN_PER_SKILL, EVAL_RETURN, EVAL_TASK_RETURN_PER_SKILL};
    // SAC: its one skill on its task, exactly its last validation.
    let root = scratch_dir("evaluate-sac");
    let run = tiny_run(&root, &["--inline"], &["mode=sac"]);
    let last = last_metrics(&run);
    let e = evaluate(&[run.to_str().unwrap()]).unwrap();
    assert_eq!((&e["discriminator"], &e["skills"], &e["tasks"]), (&Value::Null, &json!([0]), &json!(["env"])));
    assert_eq!(e["return"], last[EVAL_RETURN]);
    assert_eq!(e["per_skill"]["return"], last[EVAL_TASK_RETURN_PER_SKILL]);
    assert_eq!(e["per_skill"]["env_return"], last[EVAL_ENV_RETURN_PER_SKILL]);
    assert!(e.get("disc_accuracy").is_none(), "{e}");
    assert_eq!(e["steps_lived"], 20.0, "half_cheetah lives the run's 20 validation steps");

    // A DIAYN agent fine-tuned on a HERF task: the skill it was assigned, on that task (its
    // reward, not the env's), again its last validation.
    for sub in ["diayn", "finetune"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
    }
    let diayn = tiny_run(&root.join("diayn"), &["--inline"], &[]);
    let policy = format!("finetune.policy={}", diayn.join("checkpoint.ckpt").display());
    let tuned = tiny_run(&root.join("finetune"), &["--inline"], &["mode=finetune", "task=flip+4", &policy]);
    let last = last_metrics(&tuned);
    let config = common::config::Config::load(&tuned.join("config.toml"), &[]).unwrap();
    let skill = config.mode.fine_tuning().unwrap().assignment[0].skill;
    let e = evaluate(&[tuned.to_str().unwrap()]).unwrap();
    assert_eq!((&e["discriminator"], &e["skills"], &e["tasks"]), (&Value::Null, &json!([skill]), &json!(["flip+4"])));
    assert_eq!(e["return"], last[EVAL_RETURN]);
    assert_eq!(e["per_skill"]["return"], last[EVAL_TASK_RETURN_PER_SKILL]);
    assert_eq!(e["per_skill"]["env_return"], last[EVAL_ENV_RETURN_PER_SKILL]);
    assert_ne!(e["return"], e["env_return"], "flip+4 is not the env's reward");

    // Named, a discriminator scores every skill of the fine-tuned agent instead.
    let disc = diayn.join("checkpoint.ckpt");
    let on_disc = evaluate(&[tuned.to_str().unwrap(), "--discriminator", disc.to_str().unwrap()]).unwrap();
    assert_eq!(on_disc["discriminator"], disc.to_str().unwrap());
    assert_eq!(on_disc["per_skill"]["return"].as_array().unwrap().len(), 4, "the tiny run's 4 skills");
    assert!(on_disc["disc_accuracy"].is_number() && on_disc.get("skills").is_none(), "{on_disc}");
    std::fs::remove_dir_all(&root).unwrap();
}
