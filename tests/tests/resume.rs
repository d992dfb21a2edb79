//! Resume with real processes: a run stopped by SIGTERM or killed by SIGKILL — between
//! checkpoints too, or with its newest checkpoint damaged — continues when the same command is
//! run again. Single-process, the continuation is bit-identical to a run never stopped.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use integration_tests::{binary, epochs_written, launcher, send_signal, wait_for_epochs};
use serde_json::Value;

/// DIAYN with 3 envs per actor and 100-transition epochs, so an epoch (and its checkpoint) ends
/// inside a batch of envs; 256-wide nets make an epoch slow enough to stop in the middle.
const RUN: &str = r#"
mode = "diayn"
seed = 8
[env]
kind = "half_cheetah"
[sac]
hidden = [256, 256]
batch_size = 32
min_replay = 64
random_steps = 150
[diayn]
num_skills = 5
disc_hidden = [32]
[train]
epochs = 40
steps_per_epoch = 100
eval_every = 1
eval_max_steps = 30
checkpoint_every = 2
envs_per_actor = 3
"#;

fn args<'a>(config: &'a Path, dir: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["run", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()];
    a.extend_from_slice(extra);
    a
}

fn start(config: &Path, dir: &Path, extra: &[&str]) -> Child {
    use std::os::unix::process::CommandExt;
    Command::new(binary("launcher"))
        .args(args(config, dir, extra))
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn rerun(config: &Path, dir: &Path, extra: &[&str]) -> String {
    let out = launcher(&args(config, dir, extra));
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    stderr
}

#[test]
fn stopped_or_killed_inline_runs_resume_bit_identically() {
    let root = integration_tests::scratch_dir("resume-inline");
    let config = root.join("run.toml");
    std::fs::write(&config, RUN).unwrap();
    let whole = root.join("whole");
    rerun(&config, &whole, &["--inline"]);
    let want = integration_tests::metrics_without_time(&whole);
    assert_eq!(want.len(), 40);
    let want_ckpt = std::fs::read(whole.join("checkpoint.ckpt")).unwrap();

    // SIGTERM in epoch 4 or later: the checkpoint holds the epoch in progress; exit 143.
    let term = root.join("term");
    let child = start(&config, &term, &["--inline"]);
    wait_for_epochs(&term, 3);
    send_signal(child.id(), "TERM");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(143), "{}", String::from_utf8_lossy(&out.stderr));
    let stopped = epochs_written(&term);
    assert!(stopped < 40, "stopped at epoch {stopped}");
    assert_eq!(integration_tests::json_file(&term.join("summary.json"))["status"], "interrupted");
    // A summary edited to say finished is not believed: its metrics stop short.
    let summary = std::fs::read_to_string(term.join("summary.json")).unwrap();
    std::fs::write(term.join("summary.json"), summary.replace("\"interrupted\"", "\"finished\"")).unwrap();
    let stderr = rerun(&config, &term, &["--inline"]);
    let doubt = format!(
        "{}: summary.json says finished, but metrics.jsonl ends at {} of 4000 env steps; resuming from its checkpoint",
        term.display(),
        stopped * 100
    );
    assert!(stderr.contains(&doubt), "{stderr}");
    assert!(stderr.contains(&format!("resuming {} at epoch {stopped} (", term.display())), "{stderr}");
    assert_eq!(integration_tests::metrics_without_time(&term), want);
    assert_eq!(std::fs::read(term.join("checkpoint.ckpt")).unwrap(), want_ckpt);
    assert_eq!(integration_tests::json_file(&term.join("summary.json"))["status"], "finished");

    // SIGKILL of the whole process group, between checkpoints (every 2 epochs), then the newest
    // checkpoint damaged inside its valid structure: the resume falls back to the one before.
    let kill = root.join("kill");
    let child = start(&config, &kill, &["--inline"]);
    wait_for_epochs(&kill, 5);
    integration_tests::signal_group(child.id(), "KILL");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), None, "killed");
    let killed_at = epochs_written(&kill);
    assert!(killed_at < 40, "killed at epoch {killed_at}");
    let newest = kill.join("checkpoint.ckpt");
    let mut bytes = std::fs::read(&newest).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x10;
    std::fs::write(&newest, &bytes).unwrap();
    let stderr = rerun(&config, &kill, &["--inline"]);
    let warning = format!(
        "warning: {}: truncated or corrupt: checksum mismatch (the file was damaged after it was written); trying the checkpoint before it",
        newest.display()
    );
    assert!(stderr.contains(&warning), "{stderr}");
    assert_eq!(integration_tests::metrics_without_time(&kill), want);
    assert_eq!(std::fs::read(kill.join("checkpoint.ckpt")).unwrap(), want_ckpt);

    // The run's MCAP files read as one log: every transition once, as the summary counts them.
    assert!(kill.join("transitions.1.mcap").exists());
    let out = launcher(&["inspect", kill.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    let summary = integration_tests::json_file(&kill.join("summary.json"));
    assert_eq!(summary["transitions_inserted"], 4000);
    assert_eq!(report["transitions"], 4000);
    assert_eq!(report["channels"]["metrics"], 40);
    assert_eq!(report["complete"], true, "the killed file is cut only past what the resume superseded");
    assert_eq!(report["per_actor"], summary["per_actor"]);
    let whole_report: Value =
        serde_json::from_slice(&launcher(&["inspect", whole.to_str().unwrap(), "--json"]).stdout).unwrap();
    assert_eq!(report["per_skill"], whole_report["per_skill"], "the same episodes as the run never stopped");

    // A finished run's summary holds the checksum of the files it finished with; one changed
    // since (its structure intact) makes the run resume from its checkpoint to its end.
    let files = integration_tests::json_file(&whole.join("summary.json"))["files"].clone();
    let names: Vec<&str> = files.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(names, ["checkpoint.ckpt", "config.toml", "metrics.jsonl"]);
    let metrics = std::fs::read_to_string(whole.join("metrics.jsonl")).unwrap();
    let edited = metrics.replacen("\"epoch\":1,", "\"epoch\":1 ,", 1);
    assert_ne!(edited, metrics);
    std::fs::write(whole.join("metrics.jsonl"), &edited).unwrap();
    // The rerun says which file changed, resumes and ends with the same metrics.
    let resumes_for_changed = |name: &str| {
        let stderr = rerun(&config, &whole, &["--inline"]);
        let doubt = format!(
            "{}: summary.json says finished, but {name} is not the file it finished with (its checksum differs); resuming from its checkpoint",
            whole.display()
        );
        assert!(stderr.contains(&doubt), "{stderr}");
        assert_eq!(integration_tests::metrics_without_time(&whole), want);
    };
    resumes_for_changed("metrics.jsonl");
    assert_eq!(integration_tests::json_file(&whole.join("summary.json"))["status"], "finished");
    assert_eq!(rerun(&config, &whole, &["--inline"]), format!("{}: finished; nothing to do\n", whole.display()));
    // The checkpoint swapped for another valid one, the run's own checkpoint before it: every
    // checkpoint ends with its own CRC-32, so their whole-file CRC-32s are one number (the CRC's
    // residue) and only another checksum tells them apart. Resumed from it: the same end.
    assert_eq!(files["checkpoint.ckpt"], u64::from(crc32c::crc32c(&want_ckpt)));
    std::fs::copy(whole.join("checkpoint.1.ckpt"), whole.join("checkpoint.ckpt")).unwrap();
    resumes_for_changed("checkpoint.ckpt");
    assert_eq!(std::fs::read(whole.join("checkpoint.ckpt")).unwrap(), want_ckpt);

    // Finished: reported and left alone. Another config: refused, naming the key.
    let before = std::fs::read(kill.join("metrics.jsonl")).unwrap();
    let stderr = rerun(&config, &kill, &["--inline"]);
    assert_eq!(stderr, format!("{}: finished; nothing to do\n", kill.display()));
    assert_eq!(std::fs::read(kill.join("metrics.jsonl")).unwrap(), before);
    let out = launcher(&args(&config, &kill, &["--inline", "--set", "train.epochs=41"]));
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        format!(
            "error: {}: holds a run of another config (train.epochs is 40 there, 41 here); pass a new --run-dir\n",
            kill.display()
        )
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// A learner that keeps dying: after its third restart the launcher gives up, exits non-zero
/// and leaves a summary that says failed and why (the learner, killed, wrote none).
#[test]
fn a_learner_killed_past_its_restart_limit_leaves_a_failed_summary() {
    let root = integration_tests::scratch_dir("resume-learner-limit");
    let config = root.join("run.toml");
    std::fs::write(
        &config,
        RUN.replace("epochs = 40", "epochs = 4000").replace("envs_per_actor = 3", "envs_per_actor = 1"),
    )
    .unwrap();
    let dir = root.join("r");
    let child = start(&config, &dir, &["--actors", "1"]);
    wait_for_epochs(&dir, 1);
    let needle = dir.to_str().unwrap().to_string();
    let learner = || {
        integration_tests::processes_with(&needle)
            .into_iter()
            .find(|(_, c)| c.contains("/learner ") && c.contains("--actors"))
            .map(|(pid, _)| pid)
    };
    let mut killed = Vec::new();
    for _ in 0..4 {
        let start = Instant::now();
        let pid = loop {
            match learner() {
                Some(pid) if !killed.contains(&pid) => break pid,
                _ => assert!(start.elapsed() < Duration::from_secs(30), "no new learner after {killed:?}"),
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        send_signal(&pid, "KILL");
        killed.push(pid);
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let why = "the learner died (signal: 9 (SIGKILL)); restart limit 3 reached";
    assert!(stderr.contains(&format!("launcher: {why}")), "{stderr}");
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!((summary["status"].as_str(), summary["error"].as_str()), (Some("failed"), Some(why)));
    assert_eq!(summary["learner_restarts"], 3);
    assert!(integration_tests::processes_with(&needle).is_empty());
    std::fs::remove_dir_all(&root).unwrap();
}

/// Resume checks where its files came from: another run's MCAP log (over the run's own, or
/// dropped in beside it) or another run's checkpoint is refused in one line, and the run's own
/// files then resume; a run whose checkpoints are all gone starts over with the earlier files
/// kept aside, not overwritten.
#[test]
fn a_resume_refuses_another_runs_log_or_checkpoint() {
    let root = integration_tests::scratch_dir("resume-provenance");
    let config = root.join("run.toml");
    std::fs::write(&config, RUN).unwrap();
    let stopped = |dir: &Path, extra: &[&str], epochs: usize| {
        let mut a = vec!["--inline"];
        a.extend_from_slice(extra);
        let child = start(&config, dir, &a);
        wait_for_epochs(dir, epochs);
        send_signal(child.id(), "TERM");
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(143), "{}", String::from_utf8_lossy(&out.stderr));
        epochs_written(dir)
    };
    let (a, b) = (root.join("a"), root.join("b"));
    // b runs longer, so its log holds more transitions than a's checkpoint took.
    let at = stopped(&a, &[], 3);
    stopped(&b, &["--set", "seed=9"], at + 3);
    let keep = |dir: &Path, name: &str| std::fs::read(dir.join(name)).unwrap();
    let (a_log, a_ckpt) = (keep(&a, "transitions.mcap"), keep(&a, "checkpoint.ckpt"));
    let refused = |extra: &[&str]| {
        let mut a_args = vec!["--inline"];
        a_args.extend_from_slice(extra);
        let out = launcher(&args(&config, &a, &a_args));
        assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stderr).lines().last().unwrap().to_string()
    };
    let steps = |dir: &Path| integration_tests::json_file(&dir.join("summary.json"))["transitions_inserted"].clone();
    let log_refusal = format!(
        "error: {}: cannot resume: its MCAP files' first {} transitions are not the ones {} was trained on (a log or a checkpoint from another run?)",
        a.display(),
        steps(&a),
        a.join("checkpoint.ckpt").display()
    );

    // Another run's log over the run's own, then beside it as the next incarnation's file.
    std::fs::copy(b.join("transitions.mcap"), a.join("transitions.mcap")).unwrap();
    assert_eq!(refused(&[]), log_refusal);
    std::fs::write(a.join("transitions.mcap"), &a_log).unwrap();
    std::fs::copy(b.join("transitions.mcap"), a.join("transitions.1.mcap")).unwrap();
    assert_eq!(refused(&[]), log_refusal);
    std::fs::remove_file(a.join("transitions.1.mcap")).unwrap();

    // Another run's checkpoint (seed 9): named by the first key that differs.
    std::fs::copy(b.join("checkpoint.ckpt"), a.join("checkpoint.ckpt")).unwrap();
    assert_eq!(
        refused(&[]),
        format!(
            "error: {}: written by a run of another config (seed is 9 there, 8 in {}); cannot resume",
            a.join("checkpoint.ckpt").display(),
            a.join("config.toml").display()
        )
    );
    std::fs::write(a.join("checkpoint.ckpt"), &a_ckpt).unwrap();

    // Its own files again: it resumes and finishes.
    rerun(&config, &a, &["--inline"]);
    assert_eq!(integration_tests::json_file(&a.join("summary.json"))["status"], "finished");

    // Every checkpoint gone: a new start, the earlier log and metrics kept aside.
    for f in std::fs::read_dir(&b).unwrap().map(|e| e.unwrap().path()) {
        if f.extension().is_some_and(|e| e == "ckpt") {
            std::fs::remove_file(f).unwrap();
        }
    }
    let (b_log, b_metrics) = (keep(&b, "transitions.mcap"), keep(&b, "metrics.jsonl"));
    let out = launcher(&args(&config, &b, &["--inline", "--set", "seed=9"]));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let aside = b.join("discarded.1");
    let said = format!(
        "{}: no checkpoint to resume from; starting over (the earlier files are in {})",
        b.display(),
        aside.display()
    );
    assert!(stderr.contains(&said), "{stderr}");
    assert_eq!(std::fs::read(aside.join("transitions.mcap")).unwrap(), b_log);
    assert_eq!(std::fs::read(aside.join("metrics.jsonl")).unwrap(), b_metrics);
    assert_eq!(integration_tests::json_file(&aside.join("summary.json"))["status"], "interrupted");
    assert_eq!(integration_tests::json_file(&b.join("summary.json"))["status"], "finished");
    std::fs::remove_dir_all(&root).unwrap();
}

/// Two commands on one running directory: the second is refused at once, the first goes on.
#[test]
fn a_second_command_on_a_running_directory_is_refused() {
    let root = integration_tests::scratch_dir("resume-busy");
    let config = root.join("run.toml");
    std::fs::write(&config, RUN).unwrap();
    let dir = root.join("r");
    let child = start(&config, &dir, &["--inline"]);
    wait_for_epochs(&dir, 1);
    let out = launcher(&args(&config, &dir, &["--inline"]));
    assert_eq!(out.status.code(), Some(1));
    let pid = child.id();
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        format!("error: {}: another run is using this directory (pid {pid})\n", dir.display())
    );
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(epochs_written(&dir), 40);
    std::fs::remove_dir_all(&root).unwrap();
}

/// Reads a run directory's MCAP files with the PyPI `mcap` package and `mcap-protobuf-support`'s
/// decoder, knowing only the file format:
/// each file's channels say `first_transition`; what a file holds past the next file's is
/// superseded. Returns transitions per actor of the merged log and the step-chain errors.
fn python_reader(dir: &Path) -> Value {
    let script = r#"
import glob, json, os, sys
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema
from mcap_protobuf.decoder import DecoderFactory
d = sys.argv[1]
files = [os.path.join(d, "transitions.mcap")]
while os.path.exists(os.path.join(d, f"transitions.{len(files)}.mcap")):
    files.append(os.path.join(d, f"transitions.{len(files)}.mcap"))
parts = []
for path in files:
    first, rows, channels, decoders = 0, [], {}, {}
    with open(path, "rb") as f:
        try:
            # Record by record: a killed incarnation's file has no summary and ends mid-chunk.
            for r in StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records:
                if isinstance(r, Schema):
                    decoders[r.id] = DecoderFactory().decoder_for("protobuf", r)
                elif isinstance(r, Channel):
                    channels[r.id] = r
                    first = int(r.metadata["first_transition"])
                elif isinstance(r, Message) and channels[r.channel_id].topic.startswith("transitions"):
                    m = decoders[channels[r.channel_id].schema_id](r.data)
                    rows.append((m.actor_id, m.env_index, m.episode_id, m.step))
        except Exception:
            pass
    parts.append((first, rows))
per_actor, errors, steps = {}, 0, {}
for i, (first, rows) in enumerate(parts):
    end = min([p[0] for p in parts[i + 1:]], default=None)
    for actor, env, episode, step in rows[: None if end is None else max(end - first, 0)]:
        per_actor[str(actor)] = per_actor.get(str(actor), 0) + 1
        key = (actor, env, episode)
        if steps.get(key, 0) != step:
            errors += 1
        steps[key] = step + 1
print(json.dumps({"per_actor": per_actor, "errors": errors}))
"#;
    let out = Command::new("python3").args(["-c", script, dir.to_str().unwrap()]).output().expect("python3");
    assert!(out.status.success(), "python mcap reader: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// SIGKILL of every process of a run with 2 actor processes (launcher, learner, actors at once):
/// the same command continues it from its last checkpoint to the configured number of
/// transitions; summary, inspect and the Python reader agree.
#[test]
fn a_distributed_run_killed_outright_resumes_to_its_end() {
    let root = integration_tests::scratch_dir("resume-distributed");
    let config = root.join("run.toml");
    let text = RUN.replace("envs_per_actor = 3", "envs_per_actor = 1\nweights_every = 5");
    std::fs::write(&config, text).unwrap();
    let dir = root.join("r");
    let child = start(&config, &dir, &["--actors", "2"]);
    wait_for_epochs(&dir, 3);
    integration_tests::signal_group(child.id(), "KILL");
    child.wait_with_output().unwrap();
    let needle = dir.to_str().unwrap().to_string();
    let start = Instant::now();
    while !integration_tests::processes_with(&needle).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(10), "{:?}", integration_tests::processes_with(&needle));
        std::thread::sleep(Duration::from_millis(20));
    }
    let stderr = rerun(&config, &dir, &["--actors", "2"]);
    assert!(stderr.contains(&format!("resuming {} at epoch ", dir.display())), "{stderr}");
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["status"], "finished");
    assert_eq!(summary["transitions_inserted"], 4000);
    assert_eq!(summary["dropped"], 0);
    assert_eq!(
        integration_tests::metrics_without_time(&dir).iter().map(|m| m["epoch"].as_u64().unwrap()).collect::<Vec<_>>(),
        (1..=40).collect::<Vec<_>>()
    );
    let out = launcher(&["inspect", dir.to_str().unwrap(), "--json"]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["transitions"], 4000);
    assert_eq!(report["per_actor"], summary["per_actor"]);
    let py = python_reader(&dir);
    assert_eq!(py["errors"], 0);
    assert_eq!(py["per_actor"], summary["per_actor"]);
    std::fs::remove_dir_all(&root).unwrap();
}

/// The learner process killed in the middle of a run with actor processes: the launcher restarts
/// it from its last checkpoint with new actors, and the run completes with the configured number
/// of transitions; summary, inspect and the Python reader agree.
#[test]
fn a_killed_learner_is_restarted_from_its_checkpoint() {
    let root = integration_tests::scratch_dir("resume-learner-restart");
    let config = root.join("run.toml");
    std::fs::write(&config, RUN.replace("envs_per_actor = 3", "envs_per_actor = 1\nweights_every = 5")).unwrap();
    let dir = root.join("r");
    let child = start(&config, &dir, &["--actors", "2"]);
    wait_for_epochs(&dir, 3);
    let needle = dir.to_str().unwrap().to_string();
    let (pid, _) = integration_tests::processes_with(&needle)
        .into_iter()
        .find(|(_, c)| c.contains("/learner ") && c.contains("--actors"))
        .expect("a learner process");
    send_signal(&pid, "KILL");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "launcher: the learner died (signal: 9 (SIGKILL)); restart 1/3 from its last checkpoint in 1.0 s, with new actors"
        ),
        "{stderr}"
    );
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["status"], "finished");
    assert_eq!(summary["learner_restarts"], 1);
    assert_eq!(summary["transitions_inserted"], 4000);
    let out = launcher(&["inspect", dir.to_str().unwrap(), "--json"]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["transitions"], 4000);
    assert_eq!(report["per_actor"], summary["per_actor"]);
    let py = python_reader(&dir);
    assert_eq!((py["errors"].as_u64(), &py["per_actor"]), (Some(0), &summary["per_actor"]));
    assert!(integration_tests::processes_with(&needle).is_empty());
    std::fs::remove_dir_all(&root).unwrap();
}
