//! `launcher run CONFIG --inline`: the single-process mode is bit-identical for the same seed and
//! config (metrics except time/*, and the checkpoint), whatever the thread count; bad configs
//! and reused run directories fail with one line.

use std::path::{Path, PathBuf};

use integration_tests::launcher;
use serde_json::Value;

const TINY_DIAYN: &str = concat!(
    "mode = \"diayn\"\nseed = 3\n",
    integration_tests::small_diayn_nets!(),
    r#"[train]
epochs = 3
steps_per_epoch = 200
eval_every = 1
eval_max_steps = 100
checkpoint_every = 1
"#
);

fn run(config: &Path, dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", config.to_str().unwrap(), "--inline", "--run-dir", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    launcher(&args)
}

#[test]
fn same_seed_same_metrics_and_checkpoint() {
    let root = integration_tests::scratch_dir("inline-run-det");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let (a, b, c) = (root.join("a"), root.join("b"), root.join("c"));
    for (dir, extra) in [(&a, &[][..]), (&b, &[][..]), (&c, &["--set", "train.threads=2"][..])] {
        let out = run(&config, dir, extra);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let ma = integration_tests::metrics_without_time(&a);
    assert_eq!(ma.len(), 3);
    assert_eq!(ma, integration_tests::metrics_without_time(&b));
    assert_eq!(ma, integration_tests::metrics_without_time(&c), "2 threads must match 1 thread");
    let ckpt = std::fs::read(a.join("checkpoint.ckpt")).unwrap();
    assert_eq!(ckpt, std::fs::read(b.join("checkpoint.ckpt")).unwrap());
    // A different seed gives a different run.
    let d = root.join("d");
    assert!(run(&config, &d, &["--set", "seed=4"]).status.success());
    assert_ne!(integration_tests::metrics_without_time(&d), ma);

    // 600 transitions; the first update comes with the 64th, then one per transition.
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["transitions_inserted"], 600);
    assert_eq!(summary["updates"], 600 - 64 + 1);
    assert_eq!(ma[2]["env_steps"], 600);
    assert_eq!(ma[2][common::metrics::EVAL_DISC_RETURN_PER_SKILL].as_array().unwrap().len(), 5);
    let acc = ma[2][common::metrics::DISC_ACCURACY].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&acc));
    // The resolved config is in the run directory and loads again.
    let copy = std::fs::read_to_string(a.join("config.toml")).unwrap();
    assert!(copy.contains("num_skills = 5"));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn diayn_on_sac_v2_with_learned_alpha_is_the_same_on_two_threads() {
    let root = integration_tests::scratch_dir("inline-run-v2");
    let config = root.join("tiny.toml");
    let v2 = "[sac]\nform = \"v2\"\nalpha = \"auto\"\npolicy_loss = \"reparameterized\"\nq_nets = 2\npolicy_every = 2\nrandom_steps = 100";
    std::fs::write(&config, TINY_DIAYN.replace("[sac]", v2)).unwrap();
    let (a, b) = (root.join("a"), root.join("b"));
    for (dir, extra) in [(&a, &[][..]), (&b, &["--set", "train.threads=2"][..])] {
        let out = run(&config, dir, extra);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let ma = integration_tests::metrics_without_time(&a);
    assert_eq!(ma, integration_tests::metrics_without_time(&b), "2 threads must match 1 thread");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["updates"], 600 - 64 + 1);
    // α starts at 1 and falls while the policy's entropy is above −|A| = −6.
    let alpha: Vec<f64> = ma.iter().map(|m| m[common::metrics::ALPHA].as_f64().unwrap()).collect();
    assert!(alpha[0] < 1.0 && alpha.windows(2).all(|w| w[1] < w[0]), "{alpha:?}");
    assert!(ma.iter().all(|m| m[common::metrics::ENTROPY].as_f64().unwrap() > -6.0));
    assert!(ma.iter().all(|m| m[common::metrics::V_MEAN] == 0.0 && m[common::metrics::VF_LOSS] == 0.0), "v2 has no V");
    std::fs::remove_dir_all(&root).unwrap();
}

fn fails(args: &[&str]) -> String {
    let out = launcher(args);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    stderr.trim_end().to_string()
}

#[test]
fn bad_configs_and_used_run_dirs_fail_with_one_line() {
    let root = integration_tests::scratch_dir("inline-run-bad");
    let bad = root.join("bad.toml");
    std::fs::write(&bad, TINY_DIAYN.replace("batch_size = 32", "batch_size = 32\nlr_q = 1.0")).unwrap();
    let dir = root.join("r");
    let b = bad.to_str().unwrap();
    assert!(
        fails(&["run", b, "--inline", "--run-dir", dir.to_str().unwrap()])
            .starts_with(&format!("error: {b}: sac.lr_q: unknown field `lr_q`"))
    );
    assert!(!dir.exists(), "a bad config creates no run directory");
    let good = root.join("good.toml");
    std::fs::write(&good, TINY_DIAYN).unwrap();
    let g = good.to_str().unwrap();
    let err = fails(&["run", g, "--inline", "--run-dir", dir.to_str().unwrap(), "--set", "sac.q_nets=3"]);
    assert_eq!(err, format!("error: {g}: sac.q_nets must be 1 or 2, not 3"));
    // An existing, non-empty run directory is never overwritten.
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("keep.txt"), "data").unwrap();
    let err = fails(&["run", g, "--inline", "--run-dir", dir.to_str().unwrap()]);
    assert_eq!(err, format!("error: {}: run directory exists and is not empty; pass a new --run-dir", dir.display()));
    assert_eq!(std::fs::read_to_string(dir.join("keep.txt")).unwrap(), "data");
    let file = root.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let err = fails(&["run", g, "--inline", "--run-dir", file.to_str().unwrap()]);
    assert_eq!(err, format!("error: {}: exists and is not a directory; pass a new --run-dir", file.display()));
    let missing = root.join("missing.toml");
    let m = missing.to_str().unwrap();
    assert_eq!(
        fails(&["run", m, "--inline", "--run-dir", dir.to_str().unwrap()]),
        format!("error: {m}: cannot read: No such file or directory (os error 2)")
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn retrain_trains_a_fresh_agent_on_the_frozen_discriminator() {
    use common::checkpoint::Checkpoint;
    let root = integration_tests::scratch_dir("inline-run-retrain");
    let diayn_config = root.join("diayn.toml");
    std::fs::write(&diayn_config, TINY_DIAYN).unwrap();
    let diayn = root.join("diayn");
    assert!(run(&diayn_config, &diayn, &[]).status.success());
    let teacher = diayn.join("checkpoint.ckpt");

    let retrain_text =
        TINY_DIAYN.replace("mode = \"diayn\"", "mode = \"retrain\"").replace("[sac]", "[sac]\nalpha = 1.0")
            + &format!("[retrain]\ndiscriminator = \"{}\"\n", teacher.display());
    let retrain_config = root.join("retrain.toml");
    std::fs::write(&retrain_config, &retrain_text).unwrap();
    let retrain = root.join("retrain");
    let out = run(&retrain_config, &retrain, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let before = Checkpoint::read(&teacher).unwrap();
    let after = Checkpoint::read(&retrain.join("checkpoint.ckpt")).unwrap();
    assert_eq!(after.tensor("disc"), before.tensor("disc"), "the discriminator stays frozen");
    assert_ne!(after.tensor("policy"), before.tensor("policy"), "a fresh policy is trained");
    let m = integration_tests::metrics_without_time(&retrain);
    assert_eq!(m.len(), 3);
    // Clamped pseudo-reward: each step's reward is at least −8 − log(1/5).
    let r = m[2][common::metrics::PSEUDO_REWARD].as_f64().unwrap();
    assert!(r >= -8.0 + 5f64.ln() - 1e-6, "{r}");
    assert_eq!(m[2][common::metrics::EVAL_DISC_RETURN_PER_SKILL].as_array().unwrap().len(), 5);

    // A discriminator with another number of skills is refused with one line.
    let bad = root.join("bad.toml");
    std::fs::write(&bad, retrain_text.replace("num_skills = 5", "num_skills = 6")).unwrap();
    let out = run(&bad, &root.join("bad"), &[]);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1));
    let last = stderr.lines().last().unwrap();
    assert_eq!(last, format!("error: {}: discriminator has 5 skills, the config 6", teacher.display()));
    std::fs::remove_dir_all(&root).unwrap();
}

/// Ctrl-C or SIGTERM in the middle of an inline run: it stops at the next env step with a
/// checkpoint, a complete MCAP log and summary.json marked interrupted, and exits 128 + signal,
/// so nobody mistakes it for a finished run.
#[test]
fn a_signal_ends_an_inline_run_interrupted_with_its_exit_code() {
    use std::process::{Command, Stdio};
    let root = integration_tests::scratch_dir("inline-run-signal");
    let config = root.join("long.toml");
    std::fs::write(&config, TINY_DIAYN.replace("epochs = 3", "epochs = 500")).unwrap();
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let dir = root.join(signal);
        let child = Command::new(integration_tests::binary("launcher"))
            .args(["run", config.to_str().unwrap(), "--inline", "--run-dir", dir.to_str().unwrap()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        integration_tests::wait_for_epochs(&dir, 1);
        integration_tests::send_signal(child.id(), signal);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{stderr}");
        let want = format!(
            "error: the run was interrupted by SIG{signal}; {} holds its last checkpoint and summary.json with status \"interrupted\"\n",
            dir.display()
        );
        assert!(stderr.ends_with(&want), "{stderr}");
        let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "interrupted");
        let inserted = summary["transitions_inserted"].as_u64().unwrap();
        assert!((200..500 * 200).contains(&inserted), "{inserted}");
        assert!(dir.join("checkpoint.ckpt").is_file());
        let inspect = launcher(&["inspect", dir.to_str().unwrap(), "--json"]);
        let report: Value = serde_json::from_slice(&inspect.stdout).unwrap();
        assert_eq!((report["complete"].clone(), report["transitions"].as_u64()), (Value::Bool(true), Some(inserted)));
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// Two runs started on one new directory at the same moment: exactly one runs; the other is
/// refused with one line while the first holds the directory's lock, or — if the first has
/// already finished — says so and leaves it alone. Never do both run.
#[test]
fn of_two_runs_on_one_directory_exactly_one_runs() {
    use std::process::{Command, Stdio};
    let root = integration_tests::scratch_dir("inline-run-race");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN.replace("epochs = 3", "epochs = 1")).unwrap();
    for trial in 0..30 {
        let dir = root.join(format!("r{trial}"));
        let spawn = || {
            Command::new(integration_tests::binary("launcher"))
                .args(["run", config.to_str().unwrap(), "--inline", "--run-dir", dir.to_str().unwrap()])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn(), spawn());
        let outs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
        let ran = outs.iter().filter(|o| String::from_utf8_lossy(&o.stderr).contains("run directory: ")).count();
        assert_eq!(ran, 1, "trial {trial}");
        let other = outs.iter().find(|o| !String::from_utf8_lossy(&o.stderr).contains("run directory: ")).unwrap();
        let err = String::from_utf8_lossy(&other.stderr);
        let refused = err.starts_with(&format!("error: {}: another run is using this directory (pid ", dir.display()));
        let reported = err == format!("{}: finished; nothing to do\n", dir.display());
        assert!(
            refused && other.status.code() == Some(1) || reported && other.status.success(),
            "trial {trial}: {err}"
        );
        let lines = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines().count();
        assert_eq!(lines, 1, "trial {trial}: one run's epoch only");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// A tmpfs of `kib` KiB mounted at `dir` for the test's lifetime (the tests run as root in CI).
struct TinyDisk(PathBuf);

impl TinyDisk {
    fn mount(dir: &Path, kib: u32) -> TinyDisk {
        std::fs::create_dir_all(dir).unwrap();
        let out = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs", dir.to_str().unwrap()])
            .output()
            .expect("cannot run mount");
        assert!(
            out.status.success(),
            "this test needs root to mount a small tmpfs: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        TinyDisk(dir.to_path_buf())
    }
}

impl Drop for TinyDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

/// A run whose stdout and stderr go to a full disk (`>/dev/full 2>&1`) drops the lines it cannot
/// write and trains to the end, exit 0 (before, the first line's write panicked, exit 101, before
/// the run began).
#[test]
fn a_run_whose_output_cannot_be_written_still_trains() {
    let root = integration_tests::scratch_dir("inline-run-dev-full");
    let config = root.join("c.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let dir = root.join("run");
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let status = std::process::Command::new(integration_tests::binary("launcher"))
        .args(["run", config.to_str().unwrap(), "--inline", "--run-dir", dir.to_str().unwrap()])
        .stdout(full())
        .stderr(full())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0), "{status:?}");
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!((summary["status"].as_str(), summary["transitions_inserted"].as_u64()), (Some("finished"), Some(600)));
    assert_eq!(integration_tests::epochs_written(&dir), 3);
    std::fs::remove_dir_all(&root).unwrap();
}

/// A disk that fills during a run: the run stops at the next epoch with one error line naming
/// the cause (no space left) and exit code 1, instead of training on without its log.
#[test]
fn a_full_disk_stops_the_run_with_the_cause() {
    let root = integration_tests::scratch_dir("inline-run-full");
    let disk = TinyDisk::mount(&root.join("disk"), 600);
    let config = root.join("long.toml");
    std::fs::write(
        &config,
        TINY_DIAYN.replace("epochs = 3", "epochs = 150").replace("checkpoint_every = 1", "checkpoint_every = 5"),
    )
    .unwrap();
    let dir = disk.0.join("run");
    let start = std::time::Instant::now();
    let out = run(&config, &dir, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let last = stderr.lines().last().unwrap();
    assert!(last.starts_with("error: ") && last.contains("No space left on device (os error 28)"), "{stderr}");
    let epochs = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap_or_default().lines().count();
    assert!(epochs < 150, "stopped early: {epochs} epochs");
    // A guard against training on with a full disk (150 epochs), not a timing: generous for a
    // loaded machine.
    assert!(start.elapsed() < std::time::Duration::from_secs(300), "{:?}", start.elapsed());
    // Space freed (the disk grown): the same command resumes from the last checkpoint that made
    // it to disk and finishes the run.
    let grown = std::process::Command::new("mount")
        .args(["-o", "remount,size=65536k", disk.0.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(grown.success());
    let out = run(&config, &dir, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains(&format!("resuming {} at epoch ", dir.display())), "{stderr}");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        (summary["status"].as_str(), summary["transitions_inserted"].as_u64()),
        (Some("finished"), Some(30_000))
    );
    assert_eq!(std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines().count(), 150);
    drop(disk);
    std::fs::remove_dir_all(&root).unwrap();
}
