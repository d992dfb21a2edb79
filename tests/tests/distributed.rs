//! The distributed mode with real processes: a launcher, a learner and actor processes talking
//! over iceoryx2, every accepted transition in MCAP.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use integration_tests::{binary, epochs_written, launcher, processes_with, send_signal, wait_for};
use serde_json::Value;

/// DIAYN at a tiny budget: 3 epochs of 300 transitions, small nets.
const TINY: &str = concat!(
    "mode = \"diayn\"\nseed = 5\n",
    integration_tests::small_diayn_nets!(),
    r#"[train]
epochs = 3
steps_per_epoch = 300
eval_every = 3
eval_max_steps = 50
checkpoint_every = 0
weights_every = 5
"#
);

fn write_config(root: &Path, text: &str) -> String {
    let path = root.join("config.toml");
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn inspect(dir: &Path) -> Value {
    let out = launcher(&["inspect", dir.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Reads the MCAP file with the PyPI `mcap` package and `mcap-protobuf-support`'s generic decoder:
/// (messages per topic, decoded check result).
fn python_reader(mcap: &Path) -> Value {
    let script = r#"
import json, sys
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
counts, errors, steps = {}, 0, {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    f.seek(0)
    for schema, channel, message, m in reader.iter_decoded_messages(topics=[t for t in counts if t.startswith("transitions")]):
        if len(m.obs) != 17 or channel.topic != f"transitions/actor{m.actor_id}" or m.policy_version > m.learner_version:
            errors += 1
        key = (m.actor_id, m.env_index, m.episode_id)
        if steps.get(key, 0) != m.step:
            errors += 1
        steps[key] = m.step + 1
print(json.dumps({"counts": counts, "errors": errors}))
"#;
    let out = Command::new("python3").args(["-c", script, mcap.to_str().unwrap()]).output().expect("python3");
    assert!(out.status.success(), "python mcap reader: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn run_args<'a>(config: &'a str, dir: &'a str, actors: &'a str) -> Vec<&'a str> {
    vec!["run", config, "--actors", actors, "--run-dir", dir]
}

#[test]
fn two_actors_reach_the_learner_and_the_mcap_file() {
    let root = integration_tests::scratch_dir("distributed-smoke");
    let config = write_config(&root, TINY);
    let dir = root.join("run");
    let out = launcher(&run_args(&config, dir.to_str().unwrap(), "2"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["transitions_inserted"], 900);
    assert_eq!(summary["updates"], 900 - 64 + 1);
    assert_eq!(summary["dropped"], 0);
    assert_eq!(summary["actor_restarts"], 0);
    let per_actor = summary["per_actor"].as_object().unwrap();
    assert_eq!(per_actor.len(), 2);
    assert!(per_actor.values().all(|c| c.as_u64().unwrap() > 100), "both actors contribute: {per_actor:?}");

    let report = inspect(&dir);
    assert_eq!(report["complete"], true);
    assert_eq!(report["transitions"], 900);
    assert_eq!(&report["per_actor"], &summary["per_actor"]);
    let py = python_reader(&dir.join("transitions.mcap"));
    assert_eq!(py["errors"], 0);
    assert_eq!(py["counts"]["transitions/actor0"], summary["per_actor"]["0"]);
    assert_eq!(py["counts"]["transitions/actor1"], summary["per_actor"]["1"]);
    assert_eq!(py["counts"]["metrics"], 3);

    // A log cut short (a killed writer) is read up to the damage, and says so.
    let bytes = std::fs::read(dir.join("transitions.mcap")).unwrap();
    let cut = root.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = launcher(&["inspect", cut.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let partial: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(partial["complete"], false);
    let n = partial["transitions"].as_u64().unwrap();
    assert!(n > 0 && n < 900, "recovered {n}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("truncated"));
    let out = launcher(&["inspect", config.as_str()]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(String::from_utf8_lossy(&out.stderr).trim_end(), format!("error: {config}: not an MCAP file"));
    std::fs::remove_dir_all(&root).unwrap();
}

/// A reader of the run's output that goes away (`launcher run … 2>&1 | head -3`, a tee or an ssh
/// session that died) stops nothing: the learner and the launcher drop the lines nobody can read
/// and finish the run, every transition in the summary and the MCAP log, exit 0. (Before, the
/// next line killed the launcher by SIGPIPE and made the learner panic on the broken pipe.)
#[test]
fn a_reader_that_goes_away_stops_no_run() {
    let root = integration_tests::scratch_dir("distributed-closed-pipe");
    let config = write_config(&root, &TINY.replace("epochs = 3", "epochs = 12"));
    let dir = root.join("run");
    let (first, status) =
        integration_tests::launcher_whose_reader_goes_away(&run_args(&config, dir.to_str().unwrap(), "2"));
    assert_eq!(first, format!("run directory: {}\n", dir.display()));
    assert_eq!(status.code(), Some(0), "{status:?}");
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!((summary["status"].as_str(), summary["transitions_inserted"].as_u64()), (Some("finished"), Some(3600)));
    assert_eq!(epochs_written(&dir), 12);
    let report = inspect(&dir);
    assert_eq!((&report["complete"], &report["transitions"]), (&Value::from(true), &Value::from(3600)));
    std::fs::remove_dir_all(&root).unwrap();
}

/// Starts a 2-actor run with 128-wide nets (slow enough to interrupt) and returns once its first
/// epoch is on disk.
fn start_long_run(root: &Path, dir: &Path, epochs: usize) -> std::process::Child {
    let text =
        TINY.replace("epochs = 3", &format!("epochs = {epochs}")).replace("hidden = [32, 32]", "hidden = [128, 128]");
    let config = write_config(root, &text);
    let child = Command::new(binary("launcher"))
        .args(run_args(&config, dir.to_str().unwrap(), "2"))
        .env("CLAD_SEND_LOG", root.join("sent.log"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(wait_for(Duration::from_secs(60), || epochs_written(dir) >= 1), "no epoch finished");
    child
}

/// An actor killed with SIGKILL is restarted where the learner needs it (`resume`): every
/// transition of the run reaches the learner and the MCAP file once, including those the killed
/// actor had handed to iceoryx2 (its send log); what the restarted one sends again is dropped.
/// (That the run is also the one an undisturbed run gives: tests/tests/policy_lag.rs.)
#[test]
fn killed_actor_is_restarted_and_nothing_is_lost() {
    let root = integration_tests::scratch_dir("distributed-kill");
    let dir = root.join("run");
    let child = start_long_run(&root, &dir, 20);
    let log = std::fs::read_to_string(dir.join("actor0.log")).unwrap();
    let pid: i32 = log
        .lines()
        .find_map(|l| l.strip_prefix("actor 0 incarnation 0 generation 0 pid "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    send_signal(pid, "9");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("launcher: actor 0 exited (signal: 9 (SIGKILL)); restart 1/5 in 0.2 s"), "{stderr}");

    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["transitions_inserted"], 6000);
    assert_eq!(summary["actor_restarts"], 1);
    assert_eq!(summary["dropped"], 0, "no gaps in any episode's steps");
    assert_eq!(summary["per_actor"], serde_json::json!({"0": 3000, "1": 3000}), "the fixed order: batch by batch");
    let report = inspect(&dir);
    assert_eq!(report["transitions"], 6000);
    assert_eq!(&report["per_actor"], &summary["per_actor"]);
    assert_eq!(python_reader(&dir.join("transitions.mcap"))["errors"], 0);

    let csv = root.join("t.csv");
    let out = launcher(&["inspect", dir.to_str().unwrap(), "--actor", "0", "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success());
    let rows = integration_tests::read_csv(&csv);
    let num = |r: &std::collections::BTreeMap<String, String>, k: &str| r[k].parse::<u64>().unwrap();
    // Every transition either incarnation handed to iceoryx2 is in the MCAP file, once.
    let key = |episode: &str, step: &str| (episode.parse::<u64>().unwrap(), step.parse::<u64>().unwrap());
    let sent: std::collections::BTreeSet<(u64, u64)> = std::fs::read_to_string(root.join("sent.log"))
        .unwrap()
        .lines()
        .map(|l| l.split(' ').collect::<Vec<_>>())
        .filter(|f| f[0] == "0")
        .map(|f| key(f[1], f[2]))
        .collect();
    let logged: Vec<(u64, u64)> = rows.iter().map(|r| (num(r, "episode_id"), num(r, "step"))).collect();
    let logged_set: std::collections::BTreeSet<(u64, u64)> = logged.iter().copied().collect();
    assert_eq!(logged.len(), logged_set.len(), "a transition taken twice");
    assert!(sent.len() > 100, "the actor had sent {} transitions", sent.len());
    let lost: Vec<_> = sent.difference(&logged_set).collect();
    assert!(
        lost.is_empty(),
        "{} of {} sent transitions never arrived: {:?}",
        lost.len(),
        sent.len(),
        &lost[..lost.len().min(5)]
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn two_runs_side_by_side_do_not_interfere() {
    let root = integration_tests::scratch_dir("distributed-pair");
    let config = write_config(&root, TINY);
    let (a, b) = (root.join("a"), root.join("b"));
    let spawn = |dir: &Path, actors: &str| {
        Command::new(binary("launcher"))
            .args(run_args(&config, dir.to_str().unwrap(), actors))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (ca, cb) = (spawn(&a, "2"), spawn(&b, "1"));
    for c in [ca, cb] {
        let out = c.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    for (dir, actors) in [(&a, 2), (&b, 1)] {
        let summary = integration_tests::json_file(&dir.join("summary.json"));
        assert_eq!(summary["transitions_inserted"], 900);
        assert_eq!(summary["per_actor"].as_object().unwrap().len(), actors);
        assert_eq!(inspect(dir)["transitions"], 900);
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_config_fails_fast_without_starting_processes() {
    let root = integration_tests::scratch_dir("distributed-bad");
    let config = write_config(&root, &TINY.replace("num_skills = 5", "num_skills = 1"));
    let dir = root.join("run");
    let out = launcher(&run_args(&config, dir.to_str().unwrap(), "2"));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(stderr.trim_end(), format!("error: {config}: diayn.num_skills must be in 2..=1024, not 1"));
    assert!(!dir.exists(), "the config is checked before any directory or process is made");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn sigint_and_sigterm_stop_the_run_cleanly_and_say_so() {
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let root = integration_tests::scratch_dir(&format!("distributed-stop{signal}"));
        let dir = root.join("run");
        let child = start_long_run(&root, &dir, 200);
        send_signal(child.id(), signal);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{stderr}");
        assert!(stderr.contains("launcher: stopping (final checkpoint, MCAP finished)"), "{stderr}");
        assert!(stderr.contains(&format!("error: the run was interrupted by SIG{signal}; ")), "{stderr}");
        stopped_early_and_consistent(&dir);
        std::fs::remove_dir_all(&root).unwrap();
    }
}

/// A stop that lands while the learner and the actors are still starting (before any of them has
/// set up its ports): SIGTERM to the launcher, which forwards it at once, and Ctrl-C, which the
/// terminal sends to the whole process group, children included. The children hold these signals
/// until their handler is in place, so the learner still ends the run as interrupted (checkpoint,
/// summary, finished MCAP) instead of dying of the signal — which the pipeline would report as a
/// failed stage.
#[test]
fn a_stop_while_the_processes_start_still_ends_the_run_as_interrupted() {
    use std::os::unix::process::CommandExt;
    for (round, (signal, code)) in [("TERM", 143), ("INT", 130)].into_iter().cycle().take(6).enumerate() {
        let root = integration_tests::scratch_dir(&format!("distributed-early-stop{round}"));
        let dir = root.join("run");
        let config = write_config(&root, &TINY.replace("epochs = 3", "epochs = 200"));
        let child = Command::new(binary("launcher"))
            .args(run_args(&config, dir.to_str().unwrap(), "2"))
            .process_group(0)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let needle = dir.to_str().unwrap().to_string();
        let learner_started =
            || processes_with(&needle).iter().any(|(_, c)| c.contains("--namespace") && !c.contains("--actor-id"));
        assert!(wait_for(Duration::from_secs(30), learner_started), "no learner process");
        match signal {
            "INT" => integration_tests::signal_group(child.id(), signal),
            _ => send_signal(child.id(), signal),
        }
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "round {round}: {stderr}");
        assert!(stderr.contains(&format!("error: the run was interrupted by SIG{signal}; ")), "{stderr}");
        let summary = integration_tests::json_file(&dir.join("summary.json"));
        assert_eq!(summary["status"], "interrupted");
        assert_eq!(inspect(&dir)["complete"], true, "MCAP finished properly");
        // A checkpoint, unless the stop came before one could hold every actor's state (an actor
        // still starting under load): then the learner says the run starts over.
        let starts_over =
            "learner: the actors' states did not arrive before any checkpoint; the run starts over when run again";
        assert!(dir.join("checkpoint.ckpt").exists() || stderr.contains(starts_over), "round {round}: {stderr}");
        assert!(
            wait_for(Duration::from_secs(10), || processes_with(&needle).is_empty()),
            "{:?}",
            processes_with(&needle)
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}

/// A stopped run: summary.json says interrupted, and the MCAP log, the checkpoint and the summary
/// agree.
fn stopped_early_and_consistent(dir: &Path) {
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["status"], "interrupted");
    let inserted = summary["transitions_inserted"].as_u64().unwrap();
    assert!((300..60_000).contains(&inserted), "{inserted}");
    let report = inspect(dir);
    assert_eq!(report["complete"], true, "MCAP finished properly");
    assert_eq!(report["transitions"], inserted);
    assert!(dir.join("checkpoint.ckpt").exists());
}

/// SIGKILL of the launcher: the learner and the actors get SIGTERM from the kernel (parent-death
/// signal) and stop within seconds; the learner still writes its checkpoint and an interrupted
/// summary, and no shared-memory file of the run is left in /dev/shm.
#[test]
fn sigkill_of_the_launcher_takes_every_child_down_cleanly() {
    let root = integration_tests::scratch_dir("distributed-kill-launcher");
    let dir = root.join("run");
    let mut child = start_long_run(&root, &dir, 200);
    let needle = dir.to_str().unwrap().to_string();
    let (_, learner) = processes_with(&needle)
        .into_iter()
        .find(|(_, c)| c.contains("--namespace") && !c.contains("--actor-id"))
        .unwrap();
    let ns = learner.split_whitespace().skip_while(|a| *a != "--namespace").nth(1).unwrap().to_string();
    assert_eq!(processes_with(&needle).len(), 5, "launcher, learner, 2 actors, the evaluator");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(wait_for(Duration::from_secs(10), || processes_with(&needle).is_empty()), "{:?}", processes_with(&needle));
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["status"], "interrupted");
    assert!(dir.join("checkpoint.ckpt").is_file());
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(&ns))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// With one actor that keeps dying, the run ends once its restarts are used up: a one-line error
/// with the actor's own last error, and a non-zero exit, not a launcher waiting forever.
#[test]
fn a_run_whose_actors_all_fail_ends_with_an_error() {
    let root = integration_tests::scratch_dir("distributed-no-actor");
    let dir = root.join("run");
    let config = write_config(&root, &TINY.replace("epochs = 3", "epochs = 200"));
    // An actor binary that cannot start its env: a model path that does not exist.
    let out = Command::new(binary("launcher"))
        .args(run_args(&config, dir.to_str().unwrap(), "1"))
        .args(["--set", "env.model_path=\"/nonexistent/half_cheetah.xml\""])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("launcher: actor 0 exited"), "{stderr}");
    let last = stderr.lines().last().unwrap();
    assert_eq!(
        last,
        format!(
            "error: actor 0 failed 5 restarts, its last error: actor 0: model /nonexistent/half_cheetah.xml did not load: \
             model load failed: ParseXML: Error opening file '/nonexistent/half_cheetah.xml'; the learner stopped with its \
             checkpoint (log: {})",
            dir.join("actor0.log").display()
        )
    );
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(summary["status"], "failed");
    assert_eq!(summary["error"].as_str(), last.strip_prefix("error: "));
    assert_eq!(summary["actor_restarts"], 5);
    std::fs::remove_dir_all(&root).unwrap();
}

/// Actors that stop sending (SIGSTOP: one of two, then both) are noticed after
/// `train.actor_stall_s`, killed and restarted, and the run still completes with every
/// transition; a stopped learner (SIGSTOP, then SIGCONT) is reported instead of blamed on them.
#[test]
fn stopped_actors_are_noticed_killed_and_restarted() {
    let root = integration_tests::scratch_dir("distributed-stall");
    let dir = root.join("run");
    let text = TINY.replace("epochs = 3", "epochs = 60").replace("hidden = [32, 32]", "hidden = [128, 128]");
    let config = write_config(&root, &format!("{text}actor_stall_s = 2.0\n"));
    let child = Command::new(binary("launcher"))
        .args(run_args(&config, dir.to_str().unwrap(), "2"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(wait_for(Duration::from_secs(60), || epochs_written(&dir) >= 1), "no epoch finished");
    let actor_pids = |ids: &[u32]| -> Vec<String> {
        let procs = processes_with(dir.to_str().unwrap());
        let pid =
            |id: u32| procs.iter().find(|(_, c)| c.contains(&format!("--actor-id {id} "))).map(|(p, _)| p.clone());
        ids.iter().map(|&id| pid(id).unwrap_or_else(|| panic!("actor {id} not found"))).collect()
    };
    // A stopped learner: every actor waits, none is blamed.
    let (learner, _) = processes_with(dir.to_str().unwrap())
        .into_iter()
        .find(|(_, c)| c.contains("--namespace") && !c.contains("--actor-id"))
        .unwrap();
    send_signal(&learner, "STOP");
    std::thread::sleep(Duration::from_secs(4));
    send_signal(&learner, "CONT");
    for pid in actor_pids(&[1]) {
        send_signal(&pid, "STOP");
    }
    let log = dir.join("actor1.log");
    let restarted = |n: usize| std::fs::read_to_string(&log).map_or(0, |t| t.matches("incarnation").count()) > n;
    assert!(wait_for(Duration::from_secs(30), || restarted(1)), "actor 1 was not restarted");
    for pid in actor_pids(&[0, 1]) {
        send_signal(&pid, "STOP");
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("launcher: the learner (pid {learner}) is stopped; actors wait for it")),
        "{stderr}"
    );
    assert_eq!(stderr.matches("launcher: actor 1 sent nothing for 2 s (state T); killing it").count(), 2, "{stderr}");
    assert_eq!(stderr.matches("launcher: actor 0 sent nothing for 2 s (state T); killing it").count(), 1, "{stderr}");
    let summary = integration_tests::json_file(&dir.join("summary.json"));
    assert_eq!(
        (summary["status"].as_str(), summary["transitions_inserted"].as_u64()),
        (Some("finished"), Some(60 * 300))
    );
    assert!(summary["actor_restarts"].as_u64().unwrap() >= 3, "{summary}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// A run's iceoryx2 files belong to its user alone (`common::ipc::transport::domain`): a private
/// directory and /dev/shm files readable by the owner only, so another user cannot truncate them;
/// a file or directory another user put where the run's go is refused in one line before
/// anything waits on it, and a management file emptied (by a crash, or before this guard) is
/// made anew instead of hanging every later run.
#[test]
fn the_iceoryx2_domain_is_private_to_its_user() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let root = integration_tests::scratch_dir("distributed-domain");
    let config = write_config(&root, TINY);
    let tmp = root.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let domain = format!("probe{}", std::process::id());
    let run = |name: &str| {
        let out = Command::new(binary("launcher"))
            .args(run_args(&config, root.join(name).to_str().unwrap(), "1"))
            .env("CLAD_IPC_DOMAIN", &domain)
            .env("TMPDIR", &tmp)
            .output()
            .unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let shm_files = || -> Vec<std::path::PathBuf> {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(&format!("{domain}_")))
            .collect()
    };
    let (code, stderr) = run("ok");
    assert_eq!(code, Some(0), "{stderr}");
    let dir = tmp.join(format!("{domain}.iceoryx2"));
    assert_eq!(std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777, 0o700);
    let left = shm_files();
    let mgmt: Vec<_> = left.iter().filter(|p| p.to_string_lossy().ends_with(".global_mgmt")).collect();
    assert_eq!(mgmt.len(), 1, "{left:?}");
    for f in &left {
        assert_eq!(std::fs::metadata(f).unwrap().mode() & 0o777, 0o600, "{}", f.display());
    }

    // Emptied (a neighbour's truncation before the guard, or a crash): removed and made anew.
    std::fs::File::create(mgmt[0]).unwrap();
    let start = Instant::now();
    let (code, stderr) = run("after-truncation");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(start.elapsed() < Duration::from_secs(15), "{:?}", start.elapsed());
    assert!(std::fs::metadata(mgmt[0]).unwrap().len() > 0);

    // Another user (`nobody`, a real second uid through util-linux's setpriv; needs root): it
    // cannot truncate the run's management file, and what it puts where the run's files go is
    // refused in one line.
    let me = std::fs::metadata("/proc/self").unwrap().uid();
    if me == 0 {
        let nobody = |args: &[&str]| {
            Command::new("setpriv")
                .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
                .args(args)
                .status()
                .expect("setpriv")
                .success()
        };
        let size = std::fs::metadata(mgmt[0]).unwrap().len();
        assert!(!nobody(&["truncate", "-s", "0", mgmt[0].to_str().unwrap()]), "nobody truncated the management file");
        assert_eq!(std::fs::metadata(mgmt[0]).unwrap().len(), size);
        let foreign = std::path::PathBuf::from(format!("/dev/shm/{domain}_foreign"));
        assert!(nobody(&["touch", foreign.to_str().unwrap()]));
        let (code, stderr) = run("foreign-file");
        std::fs::remove_file(&foreign).unwrap();
        assert_eq!(code, Some(1), "{stderr}");
        assert!(
            stderr.contains(&format!(
                "iceoryx2: shared memory: {} belongs to uid 65534, not to uid 0: another user made it",
                foreign.display()
            )),
            "{stderr}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
        std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o1777)).unwrap();
        assert!(nobody(&["mkdir", "-m", "777", dir.to_str().unwrap()]));
        let (code, stderr) = run("foreign-dir");
        assert_eq!(code, Some(1), "{stderr}");
        assert!(
            stderr.contains(&format!(
                "iceoryx2: domain directory: {}: a directory, owned by uid 65534, mode 777; it must be a directory of uid 0 that only it can write",
                dir.display()
            )),
            "{stderr}"
        );
    } else {
        common::say!("not root: the other-user cases need root to run a process as another uid");
    }
    for f in shm_files() {
        let _ = std::fs::remove_file(f);
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// With a /dev/shm too small for the run's shared memory (its own, in a private mount namespace:
/// the machine's /dev/shm is never touched), a distributed run fails at once with lines naming
/// /dev/shm, what it has free and what the run needs; no process dies of SIGBUS, none restarts.
#[test]
fn a_dev_shm_too_small_is_named_not_a_sigbus() {
    let root = integration_tests::scratch_dir("small-shm");
    let config = root.join("tiny.toml");
    std::fs::write(&config, integration_tests::TINY_DIAYN).unwrap();
    let launcher = integration_tests::binary("launcher");
    for size in ["64k", "1m"] {
        let dir = root.join(size);
        let script = format!(
            "mount -t tmpfs -o size={size} tmpfs /dev/shm && exec {} run {} --actors 1 --run-dir {}",
            launcher.display(),
            config.display(),
            dir.display()
        );
        let out = std::process::Command::new("unshare").args(["-m", "sh", "-c", &script]).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{size}: {stderr}");
        // Besides the refusals, at most the launcher's pointer to them.
        let pointer = "error: learner failed (exit status: 1); see the messages above";
        let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error: ") && *l != pointer).collect();
        assert!(!lines.is_empty() && lines.len() <= 2, "{size}: {stderr}");
        assert!(!stderr.contains("SIGBUS") && !stderr.contains("restart"), "{size}: {stderr}");
        for line in lines {
            assert!(line.starts_with("error: ") && line.contains("iceoryx2: /dev/shm: "), "{size}: {stderr}");
            assert!(
                line.contains(" MB free, the shared memory of this run")
                    && line.contains(" MB more; make /dev/shm larger or run --inline"),
                "{size}: {stderr}"
            );
        }
    }
}
