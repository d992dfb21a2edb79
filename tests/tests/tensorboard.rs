//! TensorBoard event files, read with PyPI `tensorboard`'s own EventAccumulator: every number of
//! metrics.jsonl as a scalar at its env step, the config as HParams, the same after a SIGKILL and a
//! resume (no point of the part taken again), and a file damaged mid-record read up to the damage.

use std::path::Path;
use std::process::Command;

use integration_tests::{TINY_DIAYN, epochs_written, launcher, scratch_dir};
use serde_json::{Map, Value};

const READER: &str = r#"
import json, sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2
ea = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0, "tensors": 0})
ea.Reload()
scalars = {t: [[e.step, e.value] for e in ea.Scalars(t)] for t in ea.Tags()["scalars"]}
hparams = {}
for tag, content in ea.PluginTagToContent("hparams").items():
    d = plugin_data_pb2.HParamsPluginData.FromString(content)
    for k, v in d.session_start_info.hparams.items():
        hparams[k] = getattr(v, v.WhichOneof("kind"))
print(json.dumps({"scalars": scalars, "hparams": hparams}))
"#;

/// What TensorBoard reads from `path` (a run directory or one event file).
fn tensorboard(path: &Path) -> Value {
    let out = Command::new("python3").args(["-c", READER, path.to_str().unwrap()]).output().expect("python3");
    assert!(out.status.success(), "tensorboard reader: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// metrics.jsonl as TensorBoard should show it: tag → [(env steps, value as f32)].
fn expected(dir: &Path) -> Map<String, Value> {
    let mut want: Map<String, Value> = Map::new();
    for line in std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines() {
        let m: Map<String, Value> = serde_json::from_str(line).unwrap();
        let step = m["env_steps"].as_u64().unwrap();
        for (k, v) in &m {
            if let (true, Some(v)) = (k != "env_steps", v.as_f64()) {
                let points = want.entry(k.clone()).or_insert_with(|| Value::Array(Vec::new()));
                points.as_array_mut().unwrap().push(serde_json::json!([step, v as f32 as f64]));
            }
        }
    }
    want
}

fn event_file(dir: &Path) -> std::path::PathBuf {
    let files = common::logs::tensorboard::event_files(dir);
    assert_eq!(files.len(), 1, "{files:?}");
    files[0].clone()
}

#[test]
fn tensorboard_reads_every_metric_of_a_run_and_its_config() {
    let root = scratch_dir("tensorboard");
    let dir = integration_tests::tiny_run(&root, &["--inline"], &["train.epochs=6"]);
    let tb = tensorboard(&dir);
    let want = expected(&dir);
    assert!(want.contains_key("eval/return") && want.contains_key("losses/qf_loss"), "{want:?}");
    assert_eq!(tb["scalars"].as_object().unwrap(), &want);
    let hp = &tb["hparams"];
    assert_eq!((hp["mode"].as_str(), hp["seed"].as_f64()), (Some("diayn"), Some(3.0)));
    assert_eq!((hp["sac.hidden"].as_str(), hp["train.epochs"].as_f64()), (Some("[16]"), Some(6.0)));

    // Damaged mid-record (a copy cut at two thirds): read up to the damage.
    let file = event_file(&dir);
    let bytes = std::fs::read(&file).unwrap();
    let cut = root.join("cut");
    std::fs::create_dir(&cut).unwrap();
    std::fs::write(cut.join(file.file_name().unwrap()), &bytes[..bytes.len() * 2 / 3]).unwrap();
    let partial = tensorboard(&cut);
    let n = partial["scalars"]["charts/alpha"].as_array().map_or(0, Vec::len);
    let all = want["charts/alpha"].as_array().unwrap().len();
    assert!(n > 0 && n < all, "{n} of {all} epochs read before the damage");
    assert_eq!(
        partial["scalars"]["charts/alpha"].as_array().unwrap()[..n],
        want["charts/alpha"].as_array().unwrap()[..n]
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// Killed outright between checkpoints, then resumed: the epochs after the checkpoint are taken
/// again, and TensorBoard shows exactly the final metrics.jsonl, not the points of the cut part.
#[test]
fn a_killed_and_resumed_run_reads_back_equal_to_its_metrics() {
    let root = scratch_dir("tensorboard-resume");
    let config = root.join("tiny.toml");
    let text = TINY_DIAYN
        .replace("epochs = 2", "epochs = 400")
        .replace("eval_every = 2", "eval_every = 1\ncheckpoint_every = 5");
    std::fs::write(&config, text).unwrap();
    let dir = root.join("run");
    let args = ["run", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--inline"];
    let mut child = integration_tests::spawn_launcher(&args);
    integration_tests::wait_for_epochs(&dir, 8);
    child.kill().unwrap();
    child.wait().unwrap();
    let killed_at = epochs_written(&dir);
    // An epoch's metrics line is written before its event (learner/src/run.rs), so a kill between
    // the two leaves TensorBoard one epoch behind metrics.jsonl; never ahead, never different.
    let shown = tensorboard(&dir)["scalars"]["epoch"].as_array().unwrap().clone();
    assert!(shown.len() == killed_at || shown.len() + 1 == killed_at, "{} shown, {killed_at} written", shown.len());
    assert_eq!(shown[..], expected(&dir)["epoch"].as_array().unwrap()[..shown.len()]);
    let out = launcher(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    // The checkpoint of epoch 5 (every 5): epochs 6..killed_at are taken again.
    assert!(stderr.contains(&format!("resuming {} at epoch 5 (", dir.display())), "killed at {killed_at}: {stderr}");
    assert_eq!(epochs_written(&dir), 400);
    let tb = tensorboard(&dir);
    assert_eq!(tb["scalars"].as_object().unwrap(), &expected(&dir));
    event_file(&dir);
    std::fs::remove_dir_all(&root).unwrap();
}
