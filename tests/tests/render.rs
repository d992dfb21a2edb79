//! `launcher render`: a trained run's skills drawn headless (MuJoCo's renderer through Mesa's EGL)
//! to GIF clips of the asked size and frame count, whose frames change as the cheetah moves, and a
//! contact sheet of one tile per skill; clear one-line errors when it cannot.

use std::path::Path;

use integration_tests::{json_file, launcher, png_size, scratch_dir};

fn trained_run(root: &Path) -> std::path::PathBuf {
    integration_tests::tiny_run(root, &["--inline"], &[])
}

/// Every frame of a GIF: (width, height, delay, palette indices).
fn gif_frames(path: &Path) -> Vec<(u16, u16, u16, Vec<u8>)> {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let mut frames = Vec::new();
    while let Some(f) = decoder.read_next_frame().unwrap() {
        frames.push((f.width, f.height, f.delay, f.buffer.to_vec()));
    }
    frames
}

#[test]
fn renders_clips_and_a_sheet_headless() {
    let root = scratch_dir("render");
    let run = trained_run(&root);
    let out = root.join("pictures");
    let args = ["--skills", "0,3", "--steps", "30", "--size", "64x48", "--gif-every", "3", "--tile-frames", "3"];
    let mut cmd = vec!["render", run.to_str().unwrap(), "--out", out.to_str().unwrap()];
    cmd.extend(args);
    let r = launcher(&cmd);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("2 GIFs"));

    for skill in [0, 3] {
        let frames = gif_frames(&out.join(format!("skill{skill}.gif")));
        // The reset state and states 3, 6, ..., 30; 3 env steps of 0.05 s each per frame.
        assert_eq!(frames.len(), 11, "skill {skill}");
        assert!(frames.iter().all(|(w, h, delay, _)| (*w, *h, *delay) == (64, 48, 15)));
        // The camera follows the torso over a checkered floor: the picture changes as it moves.
        assert_ne!(frames[0].3, frames[10].3, "skill {skill}: first and last frames are the same picture");
    }
    assert!(!out.join("skill1.gif").exists());
    // Two tiles of 3 frames of 64×48, side by side with 4-px gaps.
    assert_eq!(png_size(&out.join("sheet.png")), (2 * (3 * 64 + 4) + 4, 48 + 2 * 4));
    let meta = json_file(&out.join("render.json"));
    assert_eq!(meta["skills"], serde_json::json!([0, 3]));
    assert_eq!(meta["tile_steps"], serde_json::json!([0, 15, 30]));
    assert_eq!(meta["env"], "half_cheetah");
    // The run as seen from the pictures' directory.
    let target = std::path::Path::new("..").join(run.strip_prefix(&root).unwrap());
    assert_eq!(meta["target"], target.display().to_string());

    // Only the sheet: no GIFs.
    let sheet_only = root.join("sheet-only");
    let r = launcher(&[
        "render",
        run.to_str().unwrap(),
        "--gif-every",
        "0",
        "--size",
        "32x32",
        "--out",
        sheet_only.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let names: Vec<String> =
        std::fs::read_dir(&sheet_only).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(names.len(), 2, "{names:?}");
    // 4 skills, 4 frames each of 32 px: one row of 4 tiles.
    assert_eq!(png_size(&sheet_only.join("sheet.png")), (4 * (4 * 32 + 4) + 4, 32 + 8));
    // A policy without skills (mode sac) is drawn as its one rollout, "skill 0".
    let sac_root = root.join("sac");
    std::fs::create_dir_all(&sac_root).unwrap();
    let sac = integration_tests::tiny_run(&sac_root, &["--inline"], &["mode=\"sac\""]);
    let pictures = sac_root.join("pictures");
    let r = launcher(&["render", sac.to_str().unwrap(), "--size", "32x32", "--out", pictures.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(json_file(&pictures.join("render.json"))["skills"], serde_json::json!([0]));
    assert_eq!(png_size(&pictures.join("sheet.png")), (4 * 32 + 8, 32 + 8));
    let r = launcher(&["render", sac.to_str().unwrap(), "--skills", "1", "--out", pictures.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("skill 1 does not exist: the agent has no skills (mode sac); its one policy is skill 0"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn says_in_one_line_why_it_cannot_render() {
    let root = scratch_dir("render-errors");
    let run = trained_run(&root);
    let out = root.join("pictures");
    let fails = |args: &[&str], envs: &[(&str, &str)]| {
        let mut cmd = std::process::Command::new(integration_tests::binary("launcher"));
        cmd.arg("render").args(args).args(["--out", out.to_str().unwrap()]);
        let r = cmd.envs(envs.iter().copied()).output().unwrap();
        assert_eq!(r.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&r.stderr).into_owned();
        assert_eq!(err.lines().count(), 1, "{err}");
        err
    };
    let r = run.to_str().unwrap();
    assert!(fails(&[r, "--skills", "4"], &[]).contains("skill 4 does not exist: the agent has 4 skills (0-3)"));
    assert_eq!(
        fails(&[r, "--skills", "0,2,0"], &[]),
        "error: --skills lists skill 0 more than once (each skill's GIF and tile is drawn once)\n"
    );
    let missing = root.join("nothing");
    assert!(fails(&[missing.to_str().unwrap()], &[]).contains("no checkpoint"));
    // No EGL vendor library: glvnd finds no driver.
    let err = fails(&[r], &[("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent.json")]);
    assert!(err.contains("cannot render offscreen") && err.contains("scripts/setup.sh"), "{err}");
    assert!(!out.exists(), "a failed render leaves no output directory");
    let r = launcher(&["render", r, "--size", "8x8", "--out", out.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2), "a bad --size is a usage error");
    // Every count a user types is bounded before anything is created (0 or huge: a usage error).
    for (command, flag, value, range) in [
        ("render", "--episodes", "0", "1 to 100"),
        ("render", "--tile-frames", "0", "1 to 64"),
        ("render", "--tile-frames", "50000", "1 to 64"),
        ("render", "--gif-every", "100000", "0 to 1000"),
        ("replay", "--gif-every", "0", "1 to 1000"),
    ] {
        let mut args = vec![command, run.to_str().unwrap(), flag, value, "--out", out.to_str().unwrap()];
        if command == "replay" {
            args.extend(["--episode", "0"]);
        }
        let r = launcher(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.starts_with(&format!("error: invalid value '{value}' for '{flag} ")), "{err}");
        assert!(err.contains(&format!("\"{value}\": expected a whole number from {range}")), "{err}");
    }
    assert!(!out.exists());
    std::fs::remove_dir_all(&root).unwrap();
}
