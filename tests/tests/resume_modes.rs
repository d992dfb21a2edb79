//! Every mode resumes exactly: a single-process run stopped right after an epoch (so the
//! checkpoint holds an epoch in progress and the actor loop mid-episode) and continued in the same
//! directory ends with the metrics (all but time/*) and checkpoint of the run never stopped.
//! In-process (the stop flag a signal would set); the signals themselves are tests/tests/resume.rs's.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use actor::inline::run_inline;
use common::config::Config;
use learner::run_dir::{Claim, Status, claim};
use serde_json::Value;

const BASE: &str = r#"
mode = "diayn"
seed = 4
[env]
kind = "half_cheetah"
[sac]
hidden = [16]
batch_size = 16
min_replay = 32
[diayn]
num_skills = 25
disc_hidden = [8]
[train]
epochs = 6
steps_per_epoch = 50
eval_every = 1
eval_max_steps = 10
checkpoint_every = 2
envs_per_actor = 2
"#;

fn config(sets: &[String]) -> Config {
    Config::parse(BASE, "base", sets).unwrap()
}

/// Runs `config` in `dir` (new or unfinished), stopping once epoch `stop_after` is written.
fn run(config: &Config, dir: &Path, stop_after: Option<u64>) -> Status {
    let Claim::Run(config, _lock) = claim(dir, config).unwrap() else { panic!("{}: finished", dir.display()) };
    let config = learner::objective::finetune::assigned_in(dir, *config).unwrap();
    let stop = AtomicBool::new(false);
    let mut progress = |m: &serde_json::Map<String, Value>| {
        if stop_after.is_some_and(|k| m["epoch"].as_u64() == Some(k)) {
            stop.store(true, Ordering::Relaxed);
        }
    };
    run_inline(&config, dir, &mut progress, &stop).unwrap().status
}

/// The whole run and the stopped-then-resumed one agree; returns the whole run's directory.
fn same_when_resumed(root: &Path, name: &str, sets: &[String]) -> PathBuf {
    let cfg = config(sets);
    let (whole, cut) = (root.join(name), root.join(format!("{name}-cut")));
    assert_eq!(run(&cfg, &whole, None), Status::Finished, "{name}");
    assert_eq!(run(&cfg, &cut, Some(3)), Status::Interrupted, "{name}");
    assert_eq!(integration_tests::metrics_without_time(&cut).len(), 3, "{name}");
    assert_eq!(run(&cfg, &cut, None), Status::Finished, "{name}");
    assert_eq!(
        integration_tests::metrics_without_time(&cut),
        integration_tests::metrics_without_time(&whole),
        "{name}"
    );
    for file in std::fs::read_dir(&whole).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()) {
        if file.ends_with(".ckpt") && !file.starts_with("checkpoint.") || file == "checkpoint.ckpt" {
            let read = |d: &Path| std::fs::read(d.join(&file)).unwrap();
            assert!(read(&cut) == read(&whole), "{name}: {file} differs");
        }
    }
    whole
}

#[test]
fn every_mode_resumes_bit_identically() {
    let root = integration_tests::scratch_dir("resume-modes");
    let path = |p: PathBuf| toml_string(&p);
    let diayn = same_when_resumed(&root, "diayn", &[]);
    let original = path(diayn.join("checkpoint.ckpt"));
    same_when_resumed(&root, "sac", &["mode=\"sac\"".into()]);
    same_when_resumed(&root, "retrain", &["mode=\"retrain\"".into(), format!("retrain.discriminator={original}")]);
    let distill = same_when_resumed(
        &root,
        "distill",
        &[
            "mode=\"distill\"".into(),
            format!("distill.teacher={original}"),
            "distill.widths=[8]".into(),
            "distill.samples_per_skill=2".into(),
        ],
    );
    let student = path(distill.join(learner::objective::distill::student_file(8)));
    same_when_resumed(
        &root,
        "curriculum",
        &[
            "mode=\"curriculum\"".into(),
            format!("curriculum.discriminators=[{student}, {original}]"),
            "curriculum.switch_epochs=[3]".into(),
            format!("retrain.discriminator={original}"),
        ],
    );
    same_when_resumed(&root, "finetune", &["mode=\"finetune\"".into(), format!("finetune.policy={original}")]);
    same_when_resumed(&root, "herf", &["mode=\"herf\"".into(), format!("finetune.policy={original}")]);
    // A critic warm-up across the cut: the resumed run (from epoch 3) must know it is over.
    let warmup =
        ["mode=\"herf\"".into(), format!("finetune.policy={original}"), "finetune.critic_warmup_epochs=2".into()];
    let held = same_when_resumed(&root, "herf-warmup", &warmup);
    let entropies = |d: &Path| {
        integration_tests::metrics_without_time(d).iter().map(|m| m["charts/entropy"].clone()).collect::<Vec<_>>()
    };
    let (warm, plain) = (entropies(&held), entropies(&root.join("herf")));
    assert_ne!(warm, plain, "the warm-up changes the run");
    std::fs::remove_dir_all(&root).unwrap();
}

fn toml_string(p: &Path) -> String {
    format!("{:?}", p.display().to_string())
}

/// A cut run continued by a command with another learner thread count runs with that count (its
/// directory's config then says so) and ends as the run never stopped at one thread does; a
/// finished run is left as it is.
#[test]
fn a_cut_run_continues_with_the_thread_count_of_the_command_that_continues_it() {
    let root = integration_tests::scratch_dir("resume-threads");
    let (whole, cut) = (root.join("whole"), root.join("cut"));
    let (one, two) = (config(&[]), config(&["train.threads=2".into()]));
    let threads_in = |d: &Path| {
        let text = std::fs::read_to_string(d.join("config.toml")).unwrap();
        Config::parse(&text, "config.toml", &[]).unwrap().train.threads
    };
    assert_eq!(run(&one, &whole, None), Status::Finished);
    assert_eq!(run(&one, &cut, Some(3)), Status::Interrupted);
    assert_eq!(threads_in(&cut), 1);
    assert_eq!(run(&two, &cut, None), Status::Finished);
    assert_eq!(threads_in(&cut), 2);
    assert_eq!(integration_tests::metrics_without_time(&cut), integration_tests::metrics_without_time(&whole));

    let before = std::fs::read(whole.join("config.toml")).unwrap();
    assert!(matches!(claim(&whole, &two).unwrap(), Claim::Finished(_)));
    assert_eq!(std::fs::read(whole.join("config.toml")).unwrap(), before, "a finished run's config is kept");
    std::fs::remove_dir_all(&root).unwrap();
}
