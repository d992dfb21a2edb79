//! Lengths and sizes read from files are bounded before they size anything: an MCAP record
//! claiming 10^12 bytes inside a chunk (uncompressed, zstd, lz4) is damage that `inspect`,
//! `replay` and a resumed run report, never an allocation that aborts the process.

use integration_tests::{launcher, mcap_with_lying_record, scratch_dir};

const TERA: u64 = 1_000_000_000_000;

#[test]
fn inspect_and_replay_report_a_lying_record_length_as_damage() {
    let root = scratch_dir("lying-mcap");
    for compression in ["", "zstd", "lz4"] {
        let path = root.join(format!("lying-{compression}.mcap"));
        std::fs::write(&path, mcap_with_lying_record(compression, TERA)).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() < 200);
        let p = path.to_str().unwrap();
        let out = launcher(&["inspect", p]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{compression}: {stderr}");
        assert!(stdout.contains("damaged: recovered 0 messages before:"), "{compression}: {stdout}");
        let out = launcher(&["replay", p, "--episode", "0"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{compression}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{compression}: {stderr}");
    }
}

const RUN: &str = concat!(
    "mode = \"diayn\"\nseed = 4\n",
    integration_tests::small_diayn_nets!(),
    "[train]\nepochs = 6\nsteps_per_epoch = 100\neval_every = 2\neval_max_steps = 20\ncheckpoint_every = 1\n"
);

#[test]
fn a_run_whose_log_ends_in_a_lying_chunk_resumes_as_if_cut_there() {
    use std::process::{Command, Stdio};
    let root = scratch_dir("lying-resume");
    let config = root.join("run.toml");
    std::fs::write(&config, RUN).unwrap();
    let run = |dir: &std::path::Path| {
        launcher(&["run", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--inline"])
    };
    let whole = root.join("whole");
    assert!(run(&whole).status.success());
    // A run killed after 3 epochs (its log ends after its last complete chunk, with no footer),
    // then a chunk whose record claims 10^12 bytes after that (as a damaged disk block could
    // leave it).
    let cut = root.join("cut");
    let child = Command::new(integration_tests::binary("launcher"))
        .args(["run", config.to_str().unwrap(), "--run-dir", cut.to_str().unwrap(), "--inline"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    integration_tests::wait_for_epochs(&cut, 3);
    integration_tests::send_signal(child.id(), "KILL");
    child.wait_with_output().unwrap();
    for compression in ["zstd", "lz4"] {
        let dir = root.join(format!("cut-{compression}"));
        assert!(Command::new("cp").arg("-a").arg(&cut).arg(&dir).status().unwrap().success());
        let lying = mcap_with_lying_record(compression, TERA);
        // The chunk alone: past the magic (8 bytes) and the header record (opcode, length, body).
        let header_len = u64::from_le_bytes(lying[9..17].try_into().unwrap()) as usize;
        let chunk = &lying[8 + 9 + header_len..];
        let log = dir.join("transitions.mcap");
        let mut bytes = std::fs::read(&log).unwrap();
        bytes.truncate(complete_records(&bytes));
        bytes.extend_from_slice(chunk);
        std::fs::write(&log, bytes).unwrap();
        let out = run(&dir);
        assert!(out.status.success(), "{compression}: {}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(
            integration_tests::metrics_without_time(&dir),
            integration_tests::metrics_without_time(&whole),
            "{compression}"
        );
    }
}

/// The length of the MCAP file `bytes` up to the end of its last complete data record: before a
/// part of a chunk a killed writer left, or before the data section's end (0x0F) if it has one.
fn complete_records(bytes: &[u8]) -> usize {
    let mut end = 8;
    while end + 9 <= bytes.len() && bytes[end] != 0x0F {
        let len = u64::from_le_bytes(bytes[end + 1..end + 9].try_into().unwrap());
        match (end as u64 + 9).checked_add(len) {
            Some(next) if next <= bytes.len() as u64 => end = next as usize,
            _ => break,
        }
    }
    end
}
