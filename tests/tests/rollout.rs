//! The README's main command: a random-policy rollout prints returns and a throughput line.

use integration_tests::launcher;

#[test]
fn rollout_prints_returns_and_rate() {
    let out = launcher(&["rollout", "--env", "half_cheetah", "--episodes", "2", "--seed", "5"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 3, "{stdout}");
    assert!(lines[0].starts_with("episode 0: return ") && lines[0].ends_with(" over 1000 steps (time limit)"));
    assert!(lines[1].starts_with("episode 1: return "));
    assert!(lines[2].starts_with("half_cheetah: 2000 env steps in "), "{}", lines[2]);
    assert!(lines[2].ends_with(" env steps/s (random policy, seed 5)"));
    // Same seed, same episodes.
    let again = launcher(&["rollout", "--env", "half_cheetah", "--episodes", "2", "--seed", "5"]);
    let again = String::from_utf8(again.stdout).unwrap();
    assert_eq!(again.lines().take(2).collect::<Vec<_>>(), lines[..2]);
}

/// A reader that closes the pipe early (`launcher … | head -1`) ends the command quietly, by
/// SIGPIPE as any Unix tool, not with a panic (exit code 101): `env-replay` of 5000 steps writes
/// ~1.7 MB of JSON lines, far beyond a pipe's buffer.
#[test]
fn a_closed_stdout_pipe_ends_the_command_quietly() {
    use std::io::{BufRead, BufReader};
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let dir = integration_tests::scratch_dir("rollout-pipe");
    let input = dir.join("replay.json");
    let actions = vec![vec![0.0; 6]; 5000];
    let zeros = vec![0.0; 9];
    let replay = serde_json::json!({"env": "half_cheetah", "qpos": zeros, "qvel": zeros, "actions": actions});
    std::fs::write(&input, replay.to_string()).unwrap();
    let mut child = Command::new(integration_tests::binary("launcher"))
        .args(["env-replay", input.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.starts_with("{\"obs\":"), "{first}");
    let out = child.wait_with_output().unwrap();
    const SIGPIPE: i32 = 13;
    assert_eq!(out.status.signal(), Some(SIGPIPE), "{:?}", out.status);
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A command that prints, with its stdout on a full disk (`>/dev/full`): one error line and exit
/// code 1, not a panic (exit 101) — `rollout` through `println!`'s replacement, `env-replay`
/// through its own writer.
#[test]
fn a_full_stdout_is_one_error_line() {
    use std::process::{Command, Stdio};
    let dir = integration_tests::scratch_dir("rollout-full");
    let input = dir.join("replay.json");
    let zeros = vec![0.0; 9];
    let replay =
        serde_json::json!({"env": "half_cheetah", "qpos": zeros, "qvel": zeros, "actions": vec![vec![0.0; 6]]});
    std::fs::write(&input, replay.to_string()).unwrap();
    for args in [
        &["rollout", "--env", "half_cheetah", "--episodes", "1", "--seed", "5"][..],
        &["env-replay", input.to_str().unwrap()],
    ] {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let out = Command::new(integration_tests::binary("launcher"))
            .args(args)
            .stdout(full)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr, "error: cannot write to stdout: No space left on device (os error 28)\n", "{args:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
