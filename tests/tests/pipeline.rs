//! `launcher pipeline`: every stage and mode at a tiny budget (diayn, distill, profile, retrain,
//! a 2-stage curriculum, distilled-only, finetune, herf), the report, resuming, and refusing to
//! reuse a stage made with another config; then the fine-tuning modes with 2 actor processes.

use std::path::Path;
use std::process::Command;

use integration_tests::{last_metrics, launcher};
use serde_json::Value;

use integration_tests::TINY_PIPELINE;

const STAGES: [(&str, u64); 10] = [
    ("diayn", 800),
    ("distill", 600),
    ("retrain", 800),
    ("curriculum", 800),
    ("distilled", 800),
    ("finetune_retrain", 400),
    ("finetune_curriculum", 400),
    ("herf_distilled", 400),
    ("herf_random", 400),
    ("profile", 0),
];

/// A HERF skill scoring's mean over its 25 tasks of each task's source skill's score.
fn selection_mean(scores: &Value) -> f64 {
    let assignment = scores["assignment"].as_array().unwrap();
    let picked = assignment
        .iter()
        .enumerate()
        .map(|(i, a)| scores["scores"][i][a["source"].as_u64().unwrap() as usize].as_f64().unwrap());
    picked.sum::<f64>() / 25.0
}

/// `launcher run CONFIG --actors 2 --run-dir DIR --set ...`, which must succeed.
fn run_with_actors(config: &Path, dir: &Path, sets: &[String]) {
    let mut args = vec!["run", config.to_str().unwrap(), "--actors", "2", "--run-dir", dir.to_str().unwrap()];
    for set in sets {
        args.extend(["--set", set.as_str()]);
    }
    let out = launcher(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

fn pipeline(config: &Path, dir: &Path) -> (bool, String) {
    pipeline_jobs(config, dir, "1")
}

/// `launcher pipeline CONFIG --run-dir DIR --jobs JOBS`: (success, stderr).
fn pipeline_jobs(config: &Path, dir: &Path, jobs: &str) -> (bool, String) {
    let out = launcher(&["pipeline", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--jobs", jobs]);
    (out.status.success(), String::from_utf8(out.stderr).unwrap())
}

/// `launcher pipeline CONFIG --run-dir DIR --only ONLY --jobs JOBS`: (exit code, stderr).
/// What `launcher pipeline CONFIG --run-dir DIR --status` prints.
fn pipeline_status(config: &Path, dir: &Path) -> String {
    let out = launcher(&["pipeline", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--status"]);
    String::from_utf8(out.stdout).unwrap()
}

fn pipeline_only(config: &Path, dir: &Path, only: &str, jobs: &str) -> (Option<i32>, String) {
    let (config, dir) = (config.to_str().unwrap(), dir.to_str().unwrap());
    let out = launcher(&["pipeline", config, "--run-dir", dir, "--only", only, "--jobs", jobs]);
    (out.status.code(), String::from_utf8(out.stderr).unwrap())
}

/// Two stages at once give each stage the results it has one at a time; a stage that fails
/// stops only the stages that need it, and the exit code and last line say so.
#[test]
fn two_jobs_give_the_same_stages_and_a_failure_stops_only_its_dependents() {
    let root = integration_tests::scratch_dir("pipeline-test-jobs");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_PIPELINE).unwrap();
    let (one, two) = (root.join("one"), root.join("two"));
    let (ok, stderr) = pipeline_jobs(&config, &one, "1");
    assert!(ok, "{stderr}");
    let (ok, stderr) = pipeline_jobs(&config, &two, "2");
    assert!(ok, "{stderr}");
    for (stage, _) in STAGES.iter().filter(|(s, _)| *s != "profile") {
        let (a, b) = (one.join("seed5").join(stage), two.join("seed5").join(stage));
        assert_eq!(integration_tests::metrics_without_time(&a), integration_tests::metrics_without_time(&b), "{stage}");
        // Equal but for the config's input paths (under each pipeline's own directory).
        let ckpt = |d: &Path| {
            let mut c = common::checkpoint::Checkpoint::read(&d.join("checkpoint.ckpt")).unwrap();
            c.meta.remove("config");
            c
        };
        assert!(ckpt(&a) == ckpt(&b), "{stage}: checkpoints differ");
    }
    let csv = |d: &Path| std::fs::read_to_string(d.join("seed5/profile/profile.csv")).unwrap();
    assert_eq!(csv(&one), csv(&two));
    assert!(two.join("report.md").exists() && two.join("logs/seed5-diayn.log").exists());
    assert!(stderr.contains("[seed 5 diayn] run directory: "), "{stderr}");
    // Again: the scheduler itself reuses every stage; no stage process starts.
    let (ok, stderr) = pipeline_jobs(&config, &two, "2");
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("done, reused").count(), STAGES.len(), "{stderr}");
    assert!(!stderr.contains("[seed 5 "), "{stderr}");

    // The retrain stage cannot load its env model: it fails; what needs it is not run.
    let broken = root.join("broken.toml");
    let text = TINY_PIPELINE.replace(
        "[pipeline.epochs]",
        "[pipeline.set]\nretrain = [\"env.model_path=\\\"/nonexistent.xml\\\"\"]\n[pipeline.epochs]",
    );
    std::fs::write(&broken, text).unwrap();
    let dir = root.join("broken");
    let (ok, stderr) = pipeline_jobs(&broken, &dir, "2");
    assert!(!ok);
    assert_eq!(
        stderr.lines().last().unwrap(),
        format!(
            "error: 1 stage(s) failed: seed 5 retrain (exit code 1); logs in {}; not run, as they need a failed stage: seed 5 finetune_retrain",
            dir.join("logs").display()
        )
    );
    for (stage, _) in STAGES.iter().filter(|(s, _)| !s.ends_with("retrain") && *s != "profile") {
        let summary = integration_tests::json_file(&dir.join("seed5").join(stage).join("summary.json"));
        assert_eq!(summary["status"], "finished", "{stage}");
    }
    assert!(!dir.join("seed5/finetune_retrain").exists());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn pipeline_runs_every_stage_resumes_and_reports() {
    let root = integration_tests::scratch_dir("pipeline-test-main");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_PIPELINE).unwrap();
    let dir = root.join("p");
    let (ok, stderr) = pipeline(&config, &dir);
    assert!(ok, "{stderr}");
    let seed = dir.join("seed5");
    for (stage, transitions) in STAGES.iter().filter(|(_, t)| *t > 0) {
        let s = integration_tests::json_file(&seed.join(stage).join("summary.json"));
        assert_eq!(s["transitions_inserted"], *transitions, "{stage}");
        assert_eq!(s["dropped"], 0, "{stage}");
    }
    // Distillation: 25 skills × 8 samples before the first student step, then one per transition.
    assert_eq!(integration_tests::json_file(&seed.join("distill/summary.json"))["updates"], 600 - 200 + 1);
    let d = last_metrics(&seed.join("distill"));
    for w in [8, 16] {
        let acc = d[format!("eval/students/w{w}/accuracy")].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&acc), "{acc}");
    }
    assert!(seed.join("distill/student_w8.ckpt").exists() && seed.join("distill/student_w16.ckpt").exists());
    // The curriculum switched to the original after epoch 2 and was scored on it throughout.
    let c = std::fs::read_to_string(seed.join("curriculum/metrics.jsonl")).unwrap();
    let rows: Vec<Value> = c.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(rows[1][common::metrics::CURRICULUM_SWITCHED_TO], 1);
    assert_eq!(
        (rows[1][common::metrics::EVAL_STAGE].clone(), rows[3][common::metrics::EVAL_STAGE].clone()),
        (0.into(), 1.into())
    );
    assert_eq!(
        rows[3][common::metrics::EVAL_RETURN],
        rows[3][common::metrics::EVAL_ORIGINAL_RETURN],
        "stage 1 is the original"
    );
    assert_eq!(last_metrics(&seed.join("distilled"))[common::metrics::EVAL_STAGE], 0);
    // Fine-tuning trains the best-scored skill; HERF gives each of its 25 tasks its own skill.
    let scores = integration_tests::json_file(&seed.join("finetune_retrain/skill_scores.json"));
    let row: Vec<f64> = scores["scores"][0].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let best = (0..row.len()).fold(0, |b, z| if row[z] > row[b] { z } else { b });
    assert_eq!(scores["assignment"][0]["skill"], best);
    let herf = integration_tests::json_file(&seed.join("herf_distilled/skill_scores.json"));
    let mut skills: Vec<u64> =
        herf["assignment"].as_array().unwrap().iter().map(|a| a["skill"].as_u64().unwrap()).collect();
    skills.sort_unstable();
    skills.dedup();
    assert_eq!(skills.len(), 25);
    // The randomly initialised baseline trains task k on skill k, without scoring.
    let random = std::fs::read_to_string(seed.join("herf_random/config.toml")).unwrap();
    assert!(random.contains("task = \"run+8\"\nskill = 0\nsource = 0\n"), "{random}");
    assert!(!random.contains("policy =") && !seed.join("herf_random/skill_scores.json").exists());
    assert_eq!(
        last_metrics(&seed.join("herf_distilled"))
            .as_object()
            .unwrap()
            .keys()
            .filter(|k| k.starts_with(common::metrics::EVAL_HERF_PREFIX))
            .count(),
        25
    );
    // `launcher evaluate` of the HERF agent is its last validation: each task on its own skill.
    let last = last_metrics(&seed.join("herf_distilled"));
    let out = launcher(&["evaluate", seed.join("herf_distilled").to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["return"], last[common::metrics::EVAL_RETURN]);
    let tasks = e["tasks"].as_array().unwrap();
    assert_eq!((tasks.len(), e["skills"].as_array().unwrap().len()), (25, 25));
    for (task, value) in tasks.iter().zip(e["per_skill"]["return"].as_array().unwrap()) {
        assert_eq!(value, &last[common::metrics::eval_herf(task.as_str().unwrap())], "{task}");
    }
    // Reward profiles: a row per discriminator (original + 2 students) and point.
    let csv = std::fs::read_to_string(seed.join("profile/profile.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 5);
    assert!(csv.lines().nth(1).unwrap().starts_with("original,0,100,"));
    // The report has every table and its plots.
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for heading in [
        "## Retraining on the original discriminator",
        "## Distilled-only vs curriculum",
        "## Distillation",
        "## Fine-tuning",
        "## HERF",
        "## Beside the thesis's five seeds (Fig. 12.4, Fig. 12.5)",
        "## Beside the CLAD paper's curves (its Fig. 1, 3, 9, 10)",
        "## Value functions over training",
    ] {
        assert!(report.contains(heading), "{heading}\n{report}");
    }
    // The thesis's five DIAYN seeds beside ours, taken at the epoch of its last validation; the
    // DIAYN agent's last Q and V epoch means.
    let diayn = last_metrics(&seed.join("diayn"));
    let (epoch, diayn_return) =
        (diayn["epoch"].as_u64().unwrap(), diayn[common::metrics::EVAL_RETURN].as_f64().unwrap());
    let thesis_row = format!(
        "| DIAYN (Fig. 12.4) | 3838, 3755, 3747, 3847, 3844 | 3806.2 | 3747..3847 | 5: {diayn_return:.1} @ {epoch} |"
    );
    assert!(report.contains(&thesis_row), "{thesis_row}\n{report}");
    let q = diayn[common::metrics::Q_MEAN].as_f64().unwrap();
    assert!(report.contains(&format!("| 5 | diayn | {epoch} | {q:.1} | ")), "{q}\n{report}");
    for svg in ["validation.svg", "distill.svg", "skills.svg", "profile.svg", "finetune.svg", "herf.svg", "values.svg"]
    {
        assert!(report.contains(&format!("]({svg})")), "{svg}");
        assert!(std::fs::read_to_string(dir.join(svg)).unwrap().starts_with("<svg"), "{svg}");
    }
    let retrain = last_metrics(&seed.join("retrain"))[common::metrics::EVAL_RETURN].as_f64().unwrap();
    assert!(report.contains(&format!("| {retrain:.1} |")), "{report}");
    assert!(
        report.starts_with(
            "# Pipeline report\n\n> A tiny budget: the machinery, not the thesis's numbers.\n> Second line.\n\n"
        ),
        "{report}"
    );
    // The skills as pictures: every skill of the three agents (25 tiles of 3 frames of 160×120, 5
    // per row), and each fine-tuned agent's trained skill (one tile of 6 frames of 240×180).
    let retrained = "the retrained agent (rewarded by the frozen DIAYN discriminator)";
    for (caption, stage) in
        [("the DIAYN agent", "diayn"), (retrained, "retrain"), ("the curriculum agent", "curriculum")]
    {
        let file = format!("pictures/{stage}_seed5/sheet.png");
        assert!(report.contains(&format!("![Skills of {caption}]({file})")), "{stage}\n{report}");
        assert_eq!(integration_tests::png_size(&dir.join(&file)), (5 * (3 * 160 + 4) + 4, 5 * (120 + 4) + 4));
    }
    for agent in ["retrain", "curriculum"] {
        let file = format!("pictures/finetune_{agent}_seed5/sheet.png");
        let scores = integration_tests::json_file(&seed.join(format!("finetune_{agent}/skill_scores.json")));
        let skill = scores["assignment"][0]["skill"].clone();
        let caption = format!("The {agent} agent fine-tuned on task env: its skill {skill}");
        assert!(report.contains(&format!("![{caption}]({file})")), "{caption}\n{report}");
        assert_eq!(integration_tests::png_size(&dir.join(&file)), (6 * 240 + 8, 180 + 8));
    }
    // HERF's table starts from the selected skills' mean return (each task's source skill).
    let selection = selection_mean(&herf);
    assert!(report.contains(&format!("| 5 | distilled | {selection:.1} |")), "{selection}\n{report}");
    assert!(report.contains("## Fine-tuning on the task (best skill; Q/V loaded with the policy, α = 1)"), "{report}");
    // `launcher report --seeds` reports other seeds than the config's: a seed not run is a row of dashes.
    let out = launcher(&["report", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--seeds", "5,6"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let two = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(two.contains("seeds [5, 6]") && two.contains("| 6 | — |\n") && two.contains("| 5 | distilled |"), "{two}");
    // Its plots name the seeds they show: seed 6 has no curve.
    assert!(two.contains("(Fig. 12.3/12.6), seeds [5]; line = the one seed (no band)"), "{two}");
    let out = launcher(&["report", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()]);
    assert!(out.status.success());
    assert_eq!(std::fs::read_to_string(dir.join("report.md")).unwrap(), report);
    // A config whose stages differ from the ones that ran is refused by `report`, which would set
    // their numbers under its name; `--status` says which stage ran another config.
    let other = root.join("hopper.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&config).unwrap().replace("kind = \"half_cheetah\"", "kind = \"hopper\""),
    )
    .unwrap();
    let out = launcher(&["report", other.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()]);
    let want = format!(
        "error: {}: ran another config than {} gives it (env.kind is \"half_cheetah\" there, \"hopper\" here); use the config it ran\n",
        seed.join("diayn").display(),
        other.display()
    );
    assert_eq!((out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned()), (Some(1), want));
    assert_eq!(std::fs::read_to_string(dir.join("report.md")).unwrap(), report);
    let status = pipeline_status(&other, &dir);
    assert!(
        status.contains("seed5/diayn: done with another config (env.kind is \"half_cheetah\" there, \"hopper\" here), epoch 4 of 4\n"),
        "{status}"
    );
    // A link planted in place of the lock, the report or a figure is refused in one line; the
    // file it points to (outside the directory) is left as it was.
    for (name, command) in [("pipeline.lock", "pipeline"), ("report.md", "report"), ("validation.svg", "report")] {
        let (path, victim) = (dir.join(name), root.join(format!("victim-{name}")));
        std::fs::rename(&path, &victim).unwrap();
        std::os::unix::fs::symlink(&victim, &path).unwrap();
        let kept = std::fs::read(&victim).unwrap();
        let out = launcher(&[command, config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
        let refusal = format!("{}: is a symbolic link; refusing to write there\n", path.display());
        assert!(stderr.starts_with("error: ") && stderr.ends_with(&refusal) && stderr.lines().count() == 1, "{stderr}");
        assert_eq!(std::fs::read(&victim).unwrap(), kept, "{name}");
        std::fs::remove_file(&path).unwrap();
        std::fs::rename(&victim, &path).unwrap();
    }

    // A second run reuses everything.
    let before = std::fs::read_to_string(seed.join("retrain/metrics.jsonl")).unwrap();
    let (ok, stderr) = pipeline(&config, &dir);
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("done, reused").count(), STAGES.len(), "{stderr}");
    assert_eq!(std::fs::read_to_string(seed.join("retrain/metrics.jsonl")).unwrap(), before);

    // The directory copied elsewhere (`cp -a`): its configs name their inputs relative to their
    // own directories, so every stage is the same stage there, reused as it is.
    let copy = root.join("copy");
    assert!(Command::new("cp").args(["-a"]).arg(&dir).arg(&copy).status().unwrap().success());
    let retrain_config = copy.join("seed5/retrain/config.toml");
    let retrain = std::fs::read_to_string(&retrain_config).unwrap();
    assert!(retrain.contains("discriminator = \"../diayn/checkpoint.ckpt\"\n"), "{retrain}");
    let (ok, stderr) = pipeline(&config, &copy);
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("done, reused").count(), STAGES.len(), "{stderr}");
    assert!(!stderr.contains("copied pipeline directory"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&retrain_config).unwrap(), retrain);
    // So does its checkpoint's header: read in the copy, it names the copy's discriminator.
    let at = copy.join("seed5/retrain/checkpoint.ckpt");
    let header = learner::stored::header(&common::checkpoint::Checkpoint::read(&at).unwrap(), &at).unwrap();
    assert_eq!(header.config.input_paths(), [copy.join("seed5/diayn/checkpoint.ckpt")]);
    // A config recorded with absolute input paths (as versions before relative ones wrote them)
    // in the directory it was copied from: the stage is known as moved, and its config is
    // rewritten relative.
    let absolute = dir.join("seed5/diayn/checkpoint.ckpt").display().to_string();
    std::fs::write(&retrain_config, retrain.replace("../diayn/checkpoint.ckpt", &absolute)).unwrap();
    let (ok, stderr) = pipeline(&config, &copy);
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("done, reused").count(), STAGES.len(), "{stderr}");
    let moved = format!(
        "{}: its inputs were in {} (a copied pipeline directory); config.toml now names them in {}",
        copy.join("seed5/retrain").display(),
        dir.display(),
        copy.display()
    );
    assert!(stderr.contains(&moved), "{stderr}");
    assert_eq!(std::fs::read_to_string(&retrain_config).unwrap(), retrain);
    let (ok, stderr) = pipeline(&config, &copy);
    assert!(ok && !stderr.contains("copied pipeline directory"), "{stderr}");

    // A stop while the report draws its skill pictures (all stages finished; ~10 s of drawing
    // here) ends the pipeline at once as interrupted, one at a time or with --jobs: the stages
    // are kept, report.md stays the one before, and the same command writes it anew.
    let report_before = std::fs::read_to_string(copy.join("report.md")).unwrap();
    for (jobs, signal, code, name) in [("1", "TERM", 143, "SIGTERM"), ("2", "INT", 130, "SIGINT")] {
        std::fs::remove_dir_all(copy.join("pictures")).unwrap();
        let (c, d) = (config.to_str().unwrap(), copy.to_str().unwrap());
        let child = integration_tests::spawn_launcher(&["pipeline", c, "--run-dir", d, "--jobs", jobs]);
        let start = std::time::Instant::now();
        while !copy.join("pictures").exists() {
            assert!(start.elapsed() < std::time::Duration::from_secs(120), "no pictures drawn");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let asked = std::time::Instant::now();
        integration_tests::send_signal(child.id(), signal);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(code), "{stderr}");
        assert!(asked.elapsed() < std::time::Duration::from_secs(5), "{:?}", asked.elapsed());
        let line = format!(
            "error: the pipeline's report was interrupted by {name}; the stages are kept; `launcher report {c} --run-dir {d}` writes it"
        );
        assert_eq!(stderr.lines().last(), Some(line.as_str()), "{stderr}");
        assert_eq!(stderr.matches("done, reused").count(), STAGES.len(), "{stderr}");
        assert_eq!(std::fs::read_to_string(copy.join("report.md")).unwrap(), report_before);
    }
    let (ok, stderr) = pipeline(&config, &copy);
    assert!(ok, "{stderr}");
    assert_eq!(std::fs::read_to_string(copy.join("report.md")).unwrap(), report_before);
    assert!(copy.join("pictures/finetune_curriculum_seed5/sheet.png").exists());

    // An unfinished stage of the same config continues from its checkpoint (here its last one:
    // nothing is left to take); nothing else reruns, nothing is moved aside.
    let stage = seed.join("finetune_curriculum");
    let before = std::fs::read_to_string(stage.join("metrics.jsonl")).unwrap();
    std::fs::remove_file(stage.join("summary.json")).unwrap();
    let (ok, stderr) = pipeline(&config, &dir);
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("done, reused").count(), STAGES.len() - 1, "{stderr}");
    assert!(stderr.contains(&format!("resuming {} at epoch 2 (400 transitions)", stage.display())), "{stderr}");
    assert_eq!(std::fs::read_to_string(stage.join("metrics.jsonl")).unwrap(), before);
    assert_eq!(integration_tests::json_file(&stage.join("summary.json"))["status"], "finished");
    let aside = std::fs::read_dir(&seed)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().contains(".incomplete-"));
    assert_eq!(aside.count(), 0);

    // A finished stage made with another config is the user's data: refused, untouched.
    let changed = root.join("changed.toml");
    std::fs::write(&changed, TINY_PIPELINE.replace("finetune = 2", "finetune = 3")).unwrap();
    let (ok, stderr) = pipeline(&changed, &dir);
    assert!(!ok);
    let line = stderr.lines().last().unwrap();
    assert_eq!(
        line,
        format!(
            "error: {}: finished with a different config (train.epochs is 2 there, 3 here); move it away or use another --run-dir",
            seed.join("finetune_retrain").display()
        )
    );
    assert!(seed.join("finetune_retrain/summary.json").exists());

    // The fine-tuning modes with 2 actor processes: each actor acts only with assigned skills.
    let herf_dist = root.join("herf_actors");
    let policy = seed.join("curriculum/checkpoint.ckpt");
    let experiment = root.join("experiment.toml");
    std::fs::write(&experiment, TINY_PIPELINE.split("[pipeline]").next().unwrap()).unwrap();
    let sets = ["mode=herf".into(), format!("finetune.policy={}", policy.display()), "train.epochs=2".into()];
    run_with_actors(&experiment, &herf_dist, &sets);
    let s = integration_tests::json_file(&herf_dist.join("summary.json"));
    assert_eq!(s["transitions_inserted"], 400);
    assert_eq!(s["dropped"], 0);
    // Which actor sent how many depends on timing (one may start late); the log holds each one's.
    let csv = root.join("herf_actors.csv");
    let out = launcher(&["inspect", herf_dist.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut logged = std::collections::BTreeMap::new();
    for r in integration_tests::read_csv(&csv) {
        *logged.entry(r["actor_id"].clone()).or_insert(0u64) += 1;
    }
    let sent: std::collections::BTreeMap<String, u64> =
        s["per_actor"].as_object().unwrap().iter().map(|(k, v)| (k.clone(), v.as_u64().unwrap())).collect();
    assert_eq!((logged.values().sum::<u64>(), &logged), (400, &sent));
    // Soft-label distillation with 2 actor processes.
    let soft = root.join("soft_actors");
    let teacher = seed.join("diayn/checkpoint.ckpt");
    let sets = ["mode=distill".into(), "distill.labels=soft".into(), format!("distill.teacher={}", teacher.display())];
    run_with_actors(&experiment, &soft, &sets);
    assert_eq!(integration_tests::json_file(&soft.join("summary.json"))["updates"], 800 - 200 + 1);
    let loss = last_metrics(&soft)["students/w8/loss"].as_f64().unwrap();
    assert!(loss.is_finite() && loss >= 0.0, "KL is non-negative: {loss}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn ant_pipeline_has_every_stage_but_herf() {
    let root = integration_tests::scratch_dir("pipeline-test-ant");
    let config = root.join("ant.toml");
    let text = TINY_PIPELINE
        .replace("kind = \"half_cheetah\"", "kind = \"ant\"")
        .replace("[train]\nepochs = 4", "[train]\nepochs = 2");
    std::fs::write(&config, text.replace("switch_epochs = [2]", "switch_epochs = [1]")).unwrap();
    let dir = root.join("p");
    let (ok, stderr) = pipeline(&config, &dir);
    assert!(ok, "{stderr}");
    let mut stages: Vec<String> = std::fs::read_dir(dir.join("seed5"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    stages.sort();
    let want = [
        "curriculum",
        "diayn",
        "distill",
        "distilled",
        "finetune_curriculum",
        "finetune_retrain",
        "profile",
        "retrain",
    ];
    assert_eq!(stages, want);
    for stage in want.iter().filter(|s| **s != "profile") {
        assert!(dir.join("seed5").join(stage).join("summary.json").exists(), "{stage}");
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("env ant") && !report.contains("## HERF"), "{report}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_pipeline_configs_fail_with_one_line() {
    let root = integration_tests::scratch_dir("pipeline-test-bad");
    let cases = [
        (
            TINY_PIPELINE.replace("switch_epochs = [2]", "switch_epochs = [2, 3]"),
            "pipeline.switch_epochs needs one entry per curriculum width (1), not 2",
        ),
        (TINY_PIPELINE.replace("[pipeline]\n", ""), "pipeline: missing field `seeds`"),
        (
            TINY_PIPELINE.replace("[pipeline.epochs]", "[pipeline.epochs]\nprofile = 3"),
            "stage kind profile is not one of",
        ),
        (
            TINY_PIPELINE.replace("mode = \"diayn\"", "mode = \"retrain\""),
            "a pipeline config describes the DIAYN stage",
        ),
    ];
    for (text, want) in cases {
        let config = root.join("bad.toml");
        std::fs::write(&config, text).unwrap();
        let dir = root.join("p");
        let (ok, stderr) = pipeline(&config, &dir);
        assert!(!ok);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(want), "{stderr}");
        assert!(!dir.exists(), "a bad pipeline config creates nothing");
    }
    // A stage whose inputs are missing, and a stage that does not exist.
    let config = root.join("good.toml");
    std::fs::write(&config, TINY_PIPELINE).unwrap();
    let dir = root.join("p");
    for (only, want) in [
        ("curriculum", format!("error: seed 5 stage curriculum: needs stage diayn finished in {}", dir.join("seed5/diayn").display())),
        ("curricula", "error: --only curricula: no such stage; stages are diayn, distill, profile, retrain, curriculum, distilled, finetune_retrain, finetune_curriculum, herf_distilled, herf_random".into()),
    ] {
        let (code, stderr) = pipeline_only(&config, &dir, only, "1");
        assert_eq!(code, Some(1));
        assert_eq!(stderr.trim_end(), want);
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// Ctrl-C (or SIGTERM) in the middle of a stage, inline or with actor processes: the pipeline
/// stops there with exit code 130 (143), runs no later stage, and its rerun continues the cut
/// stage from its checkpoint (summary.json says "interrupted") instead of reusing it.
#[test]
fn a_signal_stops_the_pipeline_and_the_cut_stage_resumes() {
    use std::time::{Duration, Instant};
    let root = integration_tests::scratch_dir("pipeline-test-signal");
    // Inline and with actor processes, one stage at a time; and stages as child processes (--jobs 2).
    for (actors, jobs) in [(0, "1"), (2, "1"), (0, "2")] {
        let config = root.join(format!("long{actors}-{jobs}.toml"));
        let text = TINY_PIPELINE.replace("seeds = [5]", &format!("seeds = [5]\nactors = {actors}"));
        std::fs::write(&config, text.replace("[pipeline.epochs]", "[pipeline.epochs]\ndiayn = 400")).unwrap();
        let dir = root.join(format!("p{actors}-{jobs}"));
        let diayn = dir.join("seed5/diayn");
        // Starts the pipeline, waits for the DIAYN stage's epoch `after` + 1, stops it with `signal`.
        let stop_during_diayn = |signal: &str, after: usize| {
            let child = integration_tests::spawn_launcher(&[
                "pipeline",
                config.to_str().unwrap(),
                "--run-dir",
                dir.to_str().unwrap(),
                "--jobs",
                jobs,
            ]);
            integration_tests::wait_for_epochs(&diayn, after + 1);
            integration_tests::send_signal(child.id(), signal);
            let out = child.wait_with_output().unwrap();
            (out.status.code(), String::from_utf8(out.stderr).unwrap())
        };
        let (code, stderr) = stop_during_diayn("INT", 0);
        assert_eq!(code, Some(130), "{stderr}");
        assert!(stderr.contains("error: seed 5 stage diayn: the run was interrupted by SIGINT; "), "{stderr}");
        assert_eq!(integration_tests::json_file(&diayn.join("summary.json"))["status"], "interrupted");
        assert!(!dir.join("seed5/distill").exists() && !dir.join("seed5/retrain").exists(), "no later stage ran");
        let first = integration_tests::epochs_written(&diayn);

        let (code, stderr) = stop_during_diayn("TERM", first);
        assert_eq!(code, Some(143), "{stderr}");
        assert!(!stderr.contains("diayn: done, reused") && !stderr.contains(" aside to "), "{stderr}");
        assert!(stderr.contains(&format!("resuming {} at epoch {first} (", diayn.display())), "{stderr}");
        assert_eq!(integration_tests::json_file(&diayn.join("summary.json"))["status"], "interrupted");
        let epochs: Vec<u64> = std::fs::read_to_string(diayn.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<Value>(l).unwrap()["epoch"].as_u64().unwrap())
            .collect();
        assert!(epochs.len() > first && epochs.iter().copied().eq(1..=epochs.len() as u64), "{epochs:?}");
        if jobs == "2" {
            // SIGKILL of the scheduler: its stages get SIGTERM (parent-death signal), checkpoint and
            // stop, releasing their directories; nothing runs on.
            let (code, _) = stop_during_diayn("KILL", epochs.len());
            assert_eq!(code, None, "killed");
            let needle = dir.to_str().unwrap().to_string();
            let start = Instant::now();
            while !integration_tests::processes_with(&needle).is_empty() {
                assert!(start.elapsed() < Duration::from_secs(10), "{:?}", integration_tests::processes_with(&needle));
                std::thread::sleep(Duration::from_millis(20));
            }
            assert_eq!(integration_tests::json_file(&diayn.join("summary.json"))["status"], "interrupted");
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// A reader of the pipeline's output that goes away (`launcher pipeline … 2>&1 | tee log` with the
/// tee killed) stops no stage, run here (--jobs 1) or as stage processes (--jobs 2): they finish,
/// the report is written, exit 0. Before, the next progress line killed the pipeline by SIGPIPE
/// before its stage's checkpoint and summary; a stage whose scheduler was SIGKILLed (its stderr a
/// pipe to it) died the same way if it printed before its parent-death SIGTERM came.
#[test]
fn a_reader_that_goes_away_stops_no_stage() {
    let root = integration_tests::scratch_dir("pipeline-test-closed-pipe");
    let config = root.join("p.toml");
    std::fs::write(&config, TINY_PIPELINE.replace("[pipeline.epochs]", "[pipeline.epochs]\ndiayn = 12")).unwrap();
    for jobs in ["1", "2"] {
        let dir = root.join(format!("p{jobs}"));
        let (config, dir_arg) = (config.to_str().unwrap(), dir.to_str().unwrap());
        let args = ["pipeline", config, "--run-dir", dir_arg, "--jobs", jobs, "--only", "diayn,distill"];
        let (first, status) = integration_tests::launcher_whose_reader_goes_away(&args);
        assert!(first.ends_with("seed 5 diayn: running 12 epochs\n"), "{first}");
        assert_eq!(status.code(), Some(0), "--jobs {jobs}: {status:?}");
        let diayn = dir.join("seed5/diayn");
        assert_eq!(integration_tests::json_file(&diayn.join("summary.json"))["status"], "finished", "--jobs {jobs}");
        assert_eq!(integration_tests::epochs_written(&diayn), 12);
        let distill = dir.join("seed5/distill");
        assert_eq!(integration_tests::json_file(&distill.join("summary.json"))["status"], "finished", "--jobs {jobs}");
        assert!(dir.join("report.md").is_file(), "--jobs {jobs}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// Two pipeline commands on one directory: the second is refused at once with the first's pid,
/// before it touches a stage or the report; the first finishes as if alone.
#[test]
fn a_second_pipeline_on_the_same_directory_is_refused() {
    let root = integration_tests::scratch_dir("pipeline-test-two");
    let config = root.join("p.toml");
    std::fs::write(&config, TINY_PIPELINE.replace("[pipeline.epochs]", "[pipeline.epochs]\ndiayn = 30")).unwrap();
    let dir = root.join("p");
    let first =
        integration_tests::spawn_launcher(&["pipeline", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()]);
    integration_tests::wait_for_epochs(&dir.join("seed5/diayn"), 1);
    for jobs in ["1", "2"] {
        let (code, stderr) = pipeline_only(&config, &dir, "diayn,distill", jobs);
        assert_eq!(code, Some(1));
        let want = format!("error: {}: another pipeline is using this directory (pid {})\n", dir.display(), first.id());
        assert_eq!(stderr, want);
    }
    assert!(!dir.join("report.md").exists() && !dir.join("seed5/distill").exists());
    // `--status` sees the stage running here (its lock's holder), without taking the lock.
    let status = pipeline_status(&config, &dir);
    let lines: Vec<&str> = status.lines().collect();
    // The stage's process: a child of the first pipeline with --jobs 2 (the default on 2 cores).
    let holder = std::fs::read_to_string(dir.join("seed5/diayn/run.lock")).unwrap();
    // With the epoch it has reached (one or more were written before --status ran, 30 at most).
    let epoch = lines[0].strip_prefix(&format!("seed5/diayn: running (pid {holder}), epoch ")).and_then(|r| {
        let (epoch, of) = r.split_once(' ')?;
        (of == "of 30").then(|| epoch.parse::<u64>().ok()).flatten()
    });
    assert!(epoch.is_some_and(|e| (1..=30).contains(&e)), "{status}");
    assert_eq!(lines[1], "seed5/distill: not started", "{status}");
    let out = first.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("report.md").exists());
    // Released with the process: the next command reuses every stage.
    let (ok, stderr) = pipeline(&config, &dir);
    assert!(ok && stderr.contains("seed 5 diayn: done, reused"), "{stderr}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// SIGKILL of a stage's own process (--jobs 2), after a Ctrl-C and a resume: the pipeline says
/// which stage was killed and how, runs nothing that needs it and exits 1; the Ctrl-C's summary is
/// gone with the resume (it no longer says how the stage ended), so `--status` tells the cut stage
/// (epochs, no summary) from one not started; the same command resumes it from its checkpoint.
#[test]
fn a_killed_stage_is_reported_and_the_same_command_resumes_it() {
    let root = integration_tests::scratch_dir("pipeline-test-stage-kill");
    let config = root.join("p.toml");
    std::fs::write(&config, TINY_PIPELINE.replace("[pipeline.epochs]", "[pipeline.epochs]\ndiayn = 30")).unwrap();
    let dir = root.join("p");
    let diayn = dir.join("seed5/diayn");
    let args = ["pipeline", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap(), "--jobs", "2"];
    let start_pipeline = || integration_tests::spawn_launcher(&[&args[..], &["--only", "diayn,distill"]].concat());
    let wait_for_epochs = |n: usize| integration_tests::wait_for_epochs(&diayn, n);
    let first = start_pipeline();
    wait_for_epochs(1);
    integration_tests::send_signal(first.id(), "INT");
    assert_eq!(first.wait_with_output().unwrap().status.code(), Some(130));
    assert_eq!(integration_tests::json_file(&diayn.join("summary.json"))["status"], "interrupted");
    let stopped_at = integration_tests::epochs_written(&diayn);

    // Resumed, past a checkpoint of its own (every 2 epochs), then killed outright.
    let second = start_pipeline();
    wait_for_epochs(stopped_at + 3);
    let stage_pid = std::fs::read_to_string(diayn.join("run.lock")).unwrap();
    integration_tests::send_signal(stage_pid.trim(), "KILL");
    let out = second.wait_with_output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(&format!("resuming {} at epoch {stopped_at} (", diayn.display())), "{stderr}");
    let want = format!(
        "error: 1 stage(s) failed: seed 5 diayn (killed by SIGKILL); logs in {}; not run, as they need a failed stage: seed 5 distill",
        dir.join("logs").display()
    );
    assert_eq!(stderr.lines().last(), Some(want.as_str()), "{stderr}");
    assert!(!diayn.join("summary.json").exists() && !dir.join("seed5/distill").exists());
    let killed_at = integration_tests::epochs_written(&diayn);
    let status = pipeline_status(&config, &dir);
    let lines: Vec<&str> = status.lines().collect();
    let row = format!("seed5/diayn: cut without a summary, resumes from its checkpoint, epoch {killed_at} of 30");
    assert_eq!((lines[0], lines[1]), (row.as_str(), "seed5/distill: not started"), "{status}");
    let (code, stderr) = pipeline_only(&config, &dir, "diayn", "1");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains(&format!("resuming {} at epoch ", diayn.display())), "{stderr}");
    assert_eq!(integration_tests::json_file(&diayn.join("summary.json"))["status"], "finished");
    std::fs::remove_dir_all(&root).unwrap();
}

/// HERF with its tasks trained apart: a fine-tuning run per task from the skill HERF's scoring
/// gives it, then their mean written as the HERF stage the report reads; switching between
/// together and apart moves the other's results aside or refuses them, never mixes them.
#[test]
fn herf_tasks_apart_run_alone_and_their_mean_is_the_herf_stage() {
    let root = integration_tests::scratch_dir("pipeline-test-herf-apart");
    let text = TINY_PIPELINE.replace("herf_agents = [\"distilled\", \"random\"]", "herf_agents = [\"retrain\"]");
    let (apart, together) = (root.join("apart.toml"), root.join("together.toml"));
    std::fs::write(&apart, text.replace("[pipeline]\n", "[pipeline]\nherf_training = \"apart\"\n")).unwrap();
    std::fs::write(&together, &text).unwrap();
    let dir = root.join("p");
    let run_jobs = |config: &Path, jobs: &str| pipeline_only(config, &dir, "diayn,retrain,herf_retrain", jobs);
    let run = |config: &Path| run_jobs(config, "1");
    // Through the scheduler: the tasks two at a time, their mean a stage process of its own.
    let (code, stderr) = run_jobs(&apart, "2");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("[seed 5 herf_retrain/hop-60] run directory: "), "{stderr}");
    assert!(stderr.contains("pipeline: seed 5 herf_retrain: the mean of its 25 tasks trained apart"), "{stderr}");
    let herf = dir.join("seed5/herf_retrain");
    let tasks: Vec<&str> = common::sim::tasks::HERF_TASKS.iter().map(|t| t.name).collect();
    let rows = |d: &Path| -> Vec<Value> {
        let text = std::fs::read_to_string(d.join("metrics.jsonl")).unwrap();
        text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    };
    let mean_rows = rows(&herf);
    let task_rows: Vec<Vec<Value>> = tasks.iter().map(|t| rows(&herf.join(t))).collect();
    let validated: Vec<u64> =
        task_rows[0].iter().filter(|r| r.get("eval/return").is_some()).map(|r| r["epoch"].as_u64().unwrap()).collect();
    assert_eq!(validated, [2]);
    assert_eq!(mean_rows.len(), 1);
    let row = &mean_rows[0];
    let at = |rows: &[Value], key: &str| rows.iter().find(|r| r["epoch"] == 2).unwrap()[key].clone();
    let returns: Vec<f64> = task_rows.iter().map(|r| at(r, "eval/return").as_f64().unwrap()).collect();
    assert_eq!(row["eval/return"].as_f64().unwrap(), returns.iter().sum::<f64>() / 25.0);
    for (t, v) in tasks.iter().zip(&returns) {
        assert_eq!(row[format!("eval/herf/{t}")].as_f64().unwrap(), *v, "{t}");
    }
    assert_eq!(row["env_steps"], 25 * 400);
    let summary = integration_tests::json_file(&herf.join("summary.json"));
    assert_eq!(
        (summary["status"].as_str(), summary["transitions_inserted"].as_u64()),
        (Some("finished"), Some(10_000))
    );
    // Each task trained alone on the skill its own scoring picked: no clones.
    let scores = integration_tests::json_file(&herf.join("skill_scores.json"));
    for (i, t) in tasks.iter().enumerate() {
        let alone = integration_tests::json_file(&herf.join(t).join("skill_scores.json"));
        assert_eq!((&scores["scores"][i], &scores["assignment"][i]), (&alone["scores"][0], &alone["assignment"][0]));
        assert!(
            alone["fresh"][0].is_f64() && scores["fresh"][i] == alone["fresh"][0],
            "{t}: validated before training"
        );
        assert_eq!(scores["assignment"][i]["skill"], scores["assignment"][i]["source"], "{t}");
        let config = std::fs::read_to_string(herf.join(t).join("config.toml")).unwrap();
        assert!(config.contains("mode = \"finetune\"") && config.contains(&format!("task = \"{t}\"")), "{config}");
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("Q/V loaded with the policy, α = 1, each task trained apart"), "{report}");
    assert!(report.contains("| 5 | herf_retrain | 2 | 10000 |") && !report.contains("herf_retrain/"), "{report}");
    let selection = selection_mean(&scores);
    let fresh = (0..25).map(|i| scores["fresh"][i].as_f64().unwrap()).sum::<f64>() / 25.0;
    assert!(report.contains(&format!("| 5 | retrain | {selection:.1} | {fresh:.1} | ")), "{report}");

    // Rerun: all reused. The mean made stale (a task run redone: its summary changed) is rewritten.
    let (code, stderr) = run(&apart);
    assert_eq!((code, stderr.matches("done, reused").count()), (Some(0), 2 + 26), "{stderr}");
    let task_summary = herf.join("hop-60/summary.json");
    let redone = std::fs::read_to_string(&task_summary).unwrap().replace("\"wall_s\": ", "\"wall_s\": 1");
    std::fs::write(&task_summary, redone).unwrap();
    let (code, stderr) = run(&apart);
    assert_eq!((code, stderr.matches("done, reused").count()), (Some(0), 2 + 25), "{stderr}");
    assert!(stderr.contains("herf_retrain: the mean of its 25 tasks"), "{stderr}");
    assert_eq!(rows(&herf), mean_rows);
    // The mean's own metrics edited, every row still valid: rewritten from its tasks, not reused.
    let metrics = herf.join("metrics.jsonl");
    let written = std::fs::read_to_string(&metrics).unwrap();
    let edited = written.replacen("\"epoch\":2", "\"epoch\":3", 1);
    assert_ne!(edited, written);
    std::fs::write(&metrics, edited).unwrap();
    let (code, stderr) = run(&apart);
    assert_eq!((code, stderr.matches("done, reused").count()), (Some(0), 2 + 25), "{stderr}");
    assert_eq!(rows(&herf), mean_rows);

    // Together on the same directory: the apart results are moved aside, HERF runs in one network;
    // its scoring of every task is the apart runs' own, number for number.
    let (code, stderr) = run(&together);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains(&format!("pipeline: moved {} aside to ", herf.display())), "{stderr}");
    let joint = integration_tests::json_file(&herf.join("skill_scores.json"));
    assert_eq!(joint["scores"], scores["scores"]);
    let sources =
        |s: &Value| -> Vec<Value> { s["assignment"].as_array().unwrap().iter().map(|a| a["source"].clone()).collect() };
    assert_eq!(sources(&joint), sources(&scores));
    // Apart again: the HERF run trained together is the user's data; refused in one line.
    let (code, stderr) = run(&apart);
    assert_eq!(code, Some(1), "{stderr}");
    let want = format!(
        "error: {}: holds HERF trained together (pipeline.herf_training = \"apart\" here); move it away or use another --run-dir",
        herf.display()
    );
    assert_eq!(stderr.lines().last().unwrap(), want);
    assert!(!herf.join("run+8").exists() && herf.join("config.toml").exists());
    // A stage that does not exist: the tasks are named once, not 25 times.
    let (code, stderr) = pipeline_only(&apart, &dir, "herf_x", "1");
    assert_eq!(code, Some(1));
    assert_eq!(
        stderr.trim_end(),
        "error: --only herf_x: no such stage; stages are diayn, distill, profile, retrain, curriculum, distilled, \
         finetune_retrain, finetune_curriculum, herf_retrain, herf_<agent>/<task> for each HERF task"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// A rebuild replaces the launcher's file while a pipeline runs (cargo writes a new file and
/// renames it over the old): the stages started after it still run, with the scheduler's code.
#[test]
fn a_rebuilt_launcher_binary_does_not_stop_a_running_pipeline() {
    let root = integration_tests::scratch_dir("pipeline-test-rebuilt");
    let config = root.join("tiny.toml");
    std::fs::write(&config, TINY_PIPELINE).unwrap();
    let bin = root.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = bin.join("launcher");
    std::fs::copy(integration_tests::binary("launcher"), &exe).unwrap();
    let dir = root.join("p");
    // A child another test's thread forked while the copy was open holds its write descriptor until
    // it execs: exec of the copy fails with ETXTBSY ("Text file busy") for that moment; try again.
    let spawn = || {
        std::process::Command::new(&exe)
            .args(["pipeline", config.to_str().unwrap(), "--run-dir", dir.to_str().unwrap()])
            .args(["--only", "diayn,distill", "--jobs", "2"])
            .stderr(std::process::Stdio::piped())
            .spawn()
    };
    let mut tries = 0;
    let child = loop {
        match spawn() {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                tries += 1;
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            other => break other.unwrap(),
        }
    };
    let started = std::time::Instant::now();
    while !dir.join("seed5/diayn/config.toml").exists() {
        assert!(started.elapsed().as_secs() < 60, "diayn never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // Replaced before the second stage starts: distill needs diayn finished.
    assert!(!dir.join("seed5/diayn/summary.json").exists(), "diayn finished before the replacement");
    std::fs::write(bin.join("launcher.new"), "#!/bin/sh\nexit 3\n").unwrap();
    std::fs::rename(bin.join("launcher.new"), &exe).unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    for stage in ["diayn", "distill"] {
        let summary = integration_tests::json_file(&dir.join("seed5").join(stage).join("summary.json"));
        assert_eq!(summary["status"], "finished", "{stage}");
    }
}

/// Hopper falls: every stage of the chain (HERF aside: its tasks are half_cheetah's) runs on
/// episodes that end early, in training and in validation.
#[test]
fn every_mode_runs_on_hopper_whose_episodes_end_in_falls() {
    let root = integration_tests::scratch_dir("pipeline-hopper");
    let config = root.join("hopper.toml");
    let text = TINY_PIPELINE.replace("kind = \"half_cheetah\"", "kind = \"hopper\"");
    std::fs::write(&config, text.replace("herf_agents = [\"distilled\", \"random\"]", "herf_agents = []")).unwrap();
    let dir = root.join("p");
    let (ok, stderr) = pipeline(&config, &dir);
    assert!(ok, "{stderr}");
    let seed = dir.join("seed5");
    let stages = ["diayn", "distill", "retrain", "curriculum", "distilled", "finetune_retrain", "finetune_curriculum"];
    for stage in stages {
        let summary = integration_tests::json_file(&seed.join(stage).join("summary.json"));
        assert_eq!(summary["status"], "finished", "{stage}");
        let metrics = integration_tests::metrics_without_time(&seed.join(stage));
        assert!(metrics.last().unwrap()["eval/return"].as_f64().is_some(), "{stage}: validated");
    }
    // A random hopper falls within tens of steps: DIAYN's first epoch (200 steps) holds several
    // whole episodes, each shorter than the 1000-step limit.
    let first = &integration_tests::metrics_without_time(&seed.join("diayn"))[0];
    assert!(first["charts/episodes"].as_u64().unwrap() >= 3, "{first}");
    assert!(!seed.join("herf_random").exists());
    assert!(std::fs::read_to_string(dir.join("report.md")).unwrap().contains("env hopper"));
    std::fs::remove_dir_all(&root).unwrap();
}
