//! Files the programs write never go through a link planted where they go, nor over a path that
//! is not a regular file: a cut run directory with a link in place of each of its files, and
//! outputs named on the command line, each refused in one line with the link's target untouched.

use std::path::Path;
use std::process::{Command, Stdio};

use integration_tests::{binary, launcher, scratch_dir, send_signal, wait_for_epochs};

const CUT: &str = concat!(
    "mode = \"diayn\"\nseed = 3\n",
    integration_tests::small_diayn_nets!(),
    "[train]\nepochs = 40\nsteps_per_epoch = 100\neval_every = 2\neval_max_steps = 20\ncheckpoint_every = 1\n"
);

/// A run of `config` stopped by SIGTERM after 3 epochs in `dir`.
fn cut_run(config: &Path, dir: &Path) {
    let child = Command::new(binary("launcher"))
        .args(["run", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--inline"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_epochs(dir, 3);
    send_signal(child.id(), "TERM");
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(143));
}

fn copy_dir(from: &Path, to: &Path) {
    assert!(Command::new("cp").arg("-a").arg(from).arg(to).status().unwrap().success());
}

/// Replaces `dir/name` by a link to a file outside `dir` holding the same bytes; the file.
fn plant(dir: &Path, name: &str, outside: &Path) -> std::path::PathBuf {
    let victim = outside.join(format!("victim-{name}"));
    match std::fs::read(dir.join(name)) {
        Ok(bytes) => std::fs::write(&victim, bytes).unwrap(),
        Err(_) => std::fs::write(&victim, "not the run's").unwrap(),
    }
    let _ = std::fs::remove_file(dir.join(name));
    std::os::unix::fs::symlink(&victim, dir.join(name)).unwrap();
    victim
}

fn stderr_lines(out: &std::process::Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stderr).lines().map(str::to_string).collect()
}

#[test]
fn a_resumed_run_refuses_every_planted_link_and_leaves_its_target() {
    let root = scratch_dir("planted-links");
    let config = root.join("run.toml");
    std::fs::write(&config, CUT).unwrap();
    let cut = root.join("cut");
    cut_run(&config, &cut);
    let outside = root.join("outside");
    std::fs::create_dir(&outside).unwrap();
    // (the file, what the refusal says before its path; None: only read, so the run goes on)
    let cases = [
        ("run.lock", Some("")),
        ("metrics.jsonl", Some("")),
        ("checkpoint.1.ckpt", Some("cannot keep the checkpoint before: ")),
        ("summary.json", Some("")),
        ("config.toml", None),
    ];
    for (name, refusal) in cases {
        let dir = root.join(format!("with-{name}"));
        copy_dir(&cut, &dir);
        let victim = plant(&dir, name, &outside);
        let before = std::fs::read(&victim).unwrap();
        let out = launcher(&["run", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--inline"]);
        assert_eq!(std::fs::read(&victim).unwrap(), before, "{name}: written through the link");
        assert!(std::fs::symlink_metadata(dir.join(name)).unwrap().file_type().is_symlink(), "{name}: replaced");
        let lines = stderr_lines(&out);
        let error: Vec<&String> = lines.iter().filter(|l| l.starts_with("error:")).collect();
        match refusal {
            Some(before_path) => {
                assert_eq!(out.status.code(), Some(1), "{name}: {lines:?}");
                let line = format!(
                    "error: {before_path}{}: is a symbolic link; refusing to write there",
                    dir.join(name).display()
                );
                assert_eq!(error, [&line], "{name}");
            }
            None => assert_eq!(out.status.code(), Some(0), "{name}: {lines:?}"),
        }
    }
}

#[test]
fn outputs_named_on_the_command_line_refuse_links_and_fifos() {
    let root = scratch_dir("planted-outputs");
    let run = integration_tests::tiny_run(&root, &["--inline"], &[]);
    let victim = root.join("victim");
    std::fs::write(&victim, "keep").unwrap();
    let link = root.join("link");
    std::os::unix::fs::symlink(&victim, &link).unwrap();
    let fifo = root.join("fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let run = run.to_str().unwrap();
    for (target, what) in [(&link, "a symbolic link"), (&fifo, "a FIFO")] {
        let t = target.to_str().unwrap();
        for args in [vec!["plot", run, "--out", t], vec!["inspect", run, "--csv", t]] {
            let out = launcher(&args);
            assert_eq!(out.status.code(), Some(1), "{args:?}");
            assert_eq!(stderr_lines(&out), [format!("error: {t}: is {what}; refusing to write there")], "{args:?}");
            assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        }
    }
}
