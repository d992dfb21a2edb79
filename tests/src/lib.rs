//! Helpers for tests that run the workspace's binaries as real processes.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// Path to a workspace binary, built first (with this test's profile) so the test never runs a
/// stale one. Test executables live in target/<profile>/deps/, binaries in target/<profile>/.
pub fn binary(name: &str) -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(repo_root()).args(["build", "--quiet", "--bins"]);
        if !cfg!(debug_assertions) {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("cannot run cargo build");
        assert!(status.success(), "cargo build --bins failed");
    });
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().join(name)
}

/// Runs `launcher ARGS...` to completion.
pub fn launcher(args: &[&str]) -> Output {
    Command::new(binary("launcher")).args(args).output().expect("cannot start launcher")
}

/// `launcher ARGS...` started: its stdout dropped, its stderr piped for `wait_with_output`.
pub fn spawn_launcher(args: &[&str]) -> Child {
    Command::new(binary("launcher"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot start launcher")
}

/// `launcher ARGS...` whose reader goes away: its stdout and stderr piped, the first line of
/// stderr read, both pipes closed, then waited for. (That line, and how it ended.)
pub fn launcher_whose_reader_goes_away(args: &[&str]) -> (String, std::process::ExitStatus) {
    use std::io::BufRead;
    let mut child = Command::new(binary("launcher"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot start launcher");
    let mut first = String::new();
    std::io::BufReader::new(child.stderr.take().expect("piped")).read_line(&mut first).unwrap();
    drop(child.stdout.take());
    (first, child.wait().unwrap())
}

/// Waits until `f` holds, up to `limit`; whether it did.
pub fn wait_for(limit: std::time::Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        if f() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    false
}

/// Waits until the run in `dir` has written `n` epochs (fails the test after 120 s, which a
/// tiny run under CI's load never needs).
pub fn wait_for_epochs(dir: &Path, n: usize) {
    let start = std::time::Instant::now();
    while epochs_written(dir) < n {
        assert!(start.elapsed() < std::time::Duration::from_secs(120), "{}: no epoch {n}", dir.display());
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// (pid, command line) of the processes whose command line mentions `needle`, this test excluded.
pub fn processes_with(needle: &str) -> Vec<(String, String)> {
    let me = std::process::id().to_string();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .filter(|(pid, _)| pid.chars().all(|c| c.is_ascii_digit()) && *pid != me)
        .filter_map(|(pid, path)| {
            Some((pid, String::from_utf8_lossy(&std::fs::read(path.join("cmdline")).ok()?).replace('\0', " ")))
        })
        .filter(|(_, cmd)| cmd.contains(needle))
        .collect()
}

/// `kill -SIGNAL PID`, which must succeed (SIGNAL as kill(1) names it: INT, TERM, STOP, 9, ...).
pub fn send_signal(pid: impl std::fmt::Display, signal: &str) {
    let status = Command::new("kill").args([format!("-{signal}"), pid.to_string()]).status().unwrap();
    assert!(status.success(), "kill -{signal} {pid}");
}

/// Epoch lines a run has written to `DIR/metrics.jsonl` so far (0 before the file exists).
pub fn epochs_written(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.jsonl")).map_or(0, |t| t.lines().count())
}

/// `kill -SIGNAL -- -PGID`: the signal to every process of a process group.
pub fn signal_group(pgid: u32, signal: &str) {
    let status = Command::new("kill").args([format!("-{signal}"), "--".into(), format!("-{pgid}")]).status().unwrap();
    assert!(status.success(), "kill -{signal} -- -{pgid}");
}

/// DIAYN at a tiny budget (4 skills, 16-wide nets, 2 epochs of 100 steps): a trained run in a
/// second, for tests that need one; they change it with `--set` (`tiny_run`).
pub const TINY_DIAYN: &str = r#"
mode = "diayn"
seed = 3
[env]
kind = "half_cheetah"
[sac]
hidden = [16]
batch_size = 16
min_replay = 32
[diayn]
num_skills = 4
disc_hidden = [16]
[train]
epochs = 2
steps_per_epoch = 100
eval_every = 2
eval_max_steps = 20
"#;

/// `launcher run TINY_DIAYN --run-dir ROOT/run` with `mode` (`--inline` or `--actors N`) and the
/// `--set` overrides `sets`, which must succeed; returns the run directory.
pub fn tiny_run(root: &Path, mode: &[&str], sets: &[&str]) -> PathBuf {
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_DIAYN).unwrap();
    let dir = root.join("run");
    let mut args = vec!["run", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()];
    args.extend(mode);
    for set in sets {
        args.extend(["--set", set]);
    }
    let out = launcher(&args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    dir
}

/// The env and networks of the small DIAYN runs of tests/tests/distributed.rs and inline_run.rs
/// (half_cheetah, 32-wide SAC, 5 skills): each test puts its seed before and its `[train]` after,
/// with `concat!`.
#[macro_export]
macro_rules! small_diayn_nets {
    () => {
        "[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [32, 32]\nbatch_size = 32\nmin_replay = 64\n[diayn]\nnum_skills = 5\ndisc_hidden = [32]\n"
    };
}

/// A pipeline at a tiny budget: every stage kind and mode (diayn, distill, profile, retrain, a
/// 2-stage curriculum, distilled-only, finetune, herf) in seconds.
pub const TINY_PIPELINE: &str = r#"
mode = "diayn"
seed = 0
[env]
kind = "half_cheetah"
[sac]
hidden = [32, 32]
batch_size = 32
min_replay = 64
[diayn]
num_skills = 25
disc_hidden = [32]
[distill]
widths = [8, 16]
samples_per_skill = 8
[train]
epochs = 4
steps_per_epoch = 200
eval_every = 2
eval_max_steps = 40
checkpoint_every = 2
[pipeline]
seeds = [5]
switch_epochs = [2]
curriculum_widths = [8]
finetune_agents = ["retrain", "curriculum"]
herf_agents = ["distilled", "random"]
note = """
A tiny budget: the machinery, not the thesis's numbers.
Second line."""
[pipeline.epochs]
distill = 3
finetune = 2
herf = 2
[pipeline.profile]
random_states = 10
high_per_skill = 2
pairs = 20
points = 5
"#;

/// A CSV file's rows, each a map from its header's column names to the row's values.
pub fn read_csv(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or("").split(',').map(str::to_string).collect();
    lines.map(|l| header.iter().cloned().zip(l.split(',').map(str::to_string)).collect()).collect()
}

/// A fresh, empty scratch directory `<temp>/<name>-<pid>` (tests run in parallel: one name each).
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The last line of a run's `metrics.jsonl`, parsed: its last epoch's metrics.
pub fn last_metrics(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    serde_json::from_str(text.lines().last().unwrap()).unwrap()
}

/// A JSON file, parsed.
pub fn json_file(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A run's `metrics.jsonl`, one object per epoch, without the wall-clock fields (`time/*`): what
/// two runs of one seed and config must agree on.
pub fn metrics_without_time(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().retain(|k, _| !k.starts_with("time/"));
            v
        })
        .collect()
}

/// (width, height) of a PNG file.
pub fn png_size(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    (reader.info().width, reader.info().height)
}

/// A small MCAP file whose chunk (compressed with `compression`: "", "zstd" or "lz4") holds one
/// message record claiming `record_len` bytes: every other length in the file is true, and the
/// chunk's CRC is 0 (none), so only the record's length is wrong.
pub fn mcap_with_lying_record(compression: &str, record_len: u64) -> Vec<u8> {
    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend((s.len() as u32).to_le_bytes());
        out.extend(s.as_bytes());
    }
    fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
        out.push(opcode);
        out.extend((body.len() as u64).to_le_bytes());
        out.extend(body);
    }
    let mut inner = vec![0x05];
    inner.extend(record_len.to_le_bytes());
    inner.extend([0u8; 22]);
    let compressed = match compression {
        "" => inner.clone(),
        "zstd" => zstd::bulk::compress(&inner, 3).unwrap(),
        "lz4" => {
            use std::io::Write;
            let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
            e.write_all(&inner).unwrap();
            let (out, result) = e.finish();
            result.unwrap();
            out
        }
        other => panic!("no compression {other}"),
    };
    let mut file = b"\x89MCAP0\r\n".to_vec();
    let mut header = Vec::new();
    string(&mut header, "");
    string(&mut header, "a damaged file");
    record(&mut file, 0x01, &header);
    let mut chunk = Vec::new();
    chunk.extend(0u64.to_le_bytes());
    chunk.extend(1u64.to_le_bytes());
    chunk.extend((inner.len() as u64).to_le_bytes());
    chunk.extend(0u32.to_le_bytes());
    string(&mut chunk, compression);
    chunk.extend((compressed.len() as u64).to_le_bytes());
    chunk.extend(&compressed);
    record(&mut file, 0x06, &chunk);
    file
}
