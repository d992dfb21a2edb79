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
