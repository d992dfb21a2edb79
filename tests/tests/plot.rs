//! `launcher plot` on a committed run's metrics: a panel per metric; a metric no run has is refused
//! in one line naming the metrics there are, before any SVG file is created.

use std::path::Path;

use integration_tests::{launcher, scratch_dir};

#[test]
fn plots_a_run_and_refuses_a_missing_metric_without_a_file() {
    let run = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/bench/sac_ant/runs/ours_cleanrl_recipe/seed0");
    let dir = scratch_dir("plot");
    let out = dir.join("p.svg");
    let (run, svg) = (run.to_str().unwrap(), out.to_str().unwrap());
    let r = launcher(&["plot", run, "--metric", "eval/return", "--metric", "charts/alpha", "--out", svg]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("<svg") && text.contains("eval/return") && text.contains("charts/alpha"));
    std::fs::remove_file(&out).unwrap();
    let r = launcher(&["plot", run, "--metric", "eval/return", "--metric", "charts/nothing", "--out", svg]);
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.starts_with("error: no values of charts/nothing in the runs (their metrics: charts/alpha, "), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out.exists(), "no SVG is left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}
