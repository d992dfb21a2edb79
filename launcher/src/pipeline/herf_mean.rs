//! Stage `herf_<agent>` when HERF's tasks are trained apart (`pipeline.herf_training = "apart"`):
//! the finished task runs `herf_<agent>/<task>` written as one HERF run, so the report reads it
//! as it reads HERF trained together — `metrics.jsonl` with, at every epoch all tasks validated,
//! `eval/return` the mean over tasks and `eval/herf/<task>` each (env steps and seconds summed
//! over the tasks), and `skill_scores.json` with each task's scores and skill. `summary.json`
//! records which task runs it was made from and a CRC-32 of each file it wrote, so a task run
//! redone, or a mean's file edited, makes it stale.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use common::files::write_atomic;
use common::metrics::{EVAL_RETURN, WALL_S, eval_herf};
use learner::run_dir::{CONFIG_FILE, METRICS_FILE, SUMMARY_FILE};
use serde_json::{Map, Value, json};

const SCORES_FILE: &str = "skill_scores.json";

/// Refuses a directory that holds a HERF run trained together (its `config.toml`): the task
/// runs go inside it and the mean would overwrite its metrics.
pub fn check_not_together(dir: &Path) -> Result<()> {
    if dir.join(CONFIG_FILE).exists() {
        bail!(
            "{}: holds HERF trained together (pipeline.herf_training = \"apart\" here); move it away or use another --run-dir",
            dir.display()
        );
    }
    Ok(())
}

/// What the mean is made of: each task's name and its run's summary (as written).
fn sources(dir: &Path, tasks: &[String]) -> Result<Vec<(String, Value)>> {
    tasks
        .iter()
        .map(|t| {
            let path = dir.join(t).join(SUMMARY_FILE);
            let text = common::files::read_text(&path).with_context(|| format!("{}: cannot read", path.display()))?;
            let summary = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
            Ok((t.clone(), summary))
        })
        .collect()
}

/// Whether `dir` holds the mean of exactly these finished task runs, its files as written.
pub fn done(dir: &Path, tasks: &[String]) -> bool {
    let (Ok(text), Ok(now)) = (common::files::read_text(dir.join(SUMMARY_FILE)), sources(dir, tasks)) else {
        return false;
    };
    let Ok(summary) = serde_json::from_str::<Value>(&text) else { return false };
    let Some(written) = summary.get("written").and_then(Value::as_object) else { return false };
    let intact = |(name, crc): (&String, &Value)| {
        common::files::read(dir.join(name)).is_ok_and(|bytes| crc.as_u64() == Some(crc32fast::hash(&bytes).into()))
    };
    summary.get("tasks") == Some(&Value::Object(now.into_iter().collect())) && written.iter().all(intact)
}

/// Writes the mean of the finished task runs `dir/<task>` into `dir`.
pub fn write(dir: &Path, tasks: &[String]) -> Result<()> {
    check_not_together(dir)?;
    let sources = sources(dir, tasks)?;
    let mut per_task: Vec<BTreeMap<u64, Map<String, Value>>> = Vec::new();
    for t in tasks {
        let rows = crate::tools::plot::read_metrics(&dir.join(t))?;
        per_task.push(rows.into_iter().filter_map(|r| Some((r.get("epoch")?.as_u64()?, r))).collect());
    }
    let validated = |rows: &BTreeMap<u64, Map<String, Value>>, e: u64| rows.get(&e)?.get(EVAL_RETURN)?.as_f64();
    let epochs: Vec<u64> =
        per_task[0].keys().copied().filter(|&e| per_task.iter().all(|rows| validated(rows, e).is_some())).collect();
    if epochs.is_empty() {
        bail!("{}: its task runs share no validated epoch", dir.display());
    }
    let mut metrics = String::new();
    let sum = |e: u64, key: &str| {
        per_task.iter().map(|rows| rows[&e].get(key).and_then(Value::as_f64).unwrap_or(0.0)).sum::<f64>()
    };
    let mut last_mean = 0.0;
    let mut rows = Vec::new();
    for &e in &epochs {
        let mut row = Map::new();
        row.insert("epoch".into(), json!(e));
        row.insert("env_steps".into(), json!(sum(e, "env_steps") as u64));
        row.insert(WALL_S.into(), json!(sum(e, WALL_S)));
        let returns: Vec<f64> = per_task.iter().map(|rows| validated(rows, e).expect("filtered")).collect();
        last_mean = returns.iter().sum::<f64>() / returns.len() as f64;
        row.insert(EVAL_RETURN.into(), json!(last_mean));
        for (t, v) in tasks.iter().zip(&returns) {
            row.insert(eval_herf(t), json!(v));
        }
        metrics += &serde_json::to_string(&row)?;
        metrics.push('\n');
        rows.push(row);
    }
    let mut written = Map::new();
    let mut put = |name: &str, bytes: &[u8]| {
        written.insert(name.into(), json!(crc32fast::hash(bytes)));
        write_atomic(&dir.join(name), bytes)
    };
    put(METRICS_FILE, metrics.as_bytes())?;
    common::logs::tensorboard::EventWriter::rewrite(dir, &rows, &[])
        .context("cannot write the TensorBoard event file")?;
    if let Some(scores) = scores(dir, tasks)? {
        put(SCORES_FILE, serde_json::to_string_pretty(&scores)?.as_bytes())?;
    }
    let transitions: u64 = sources.iter().filter_map(|(_, s)| s["transitions_inserted"].as_u64()).sum();
    let summary = json!({
        "status": "finished",
        "transitions_inserted": transitions,
        "final_eval_return": last_mean,
        "tasks": sources.into_iter().collect::<Map<String, Value>>(),
        "written": written,
    });
    write_atomic(&dir.join(SUMMARY_FILE), serde_json::to_string_pretty(&summary)?.as_bytes())?;
    Ok(())
}

/// Every task's scoring (one task each) as one HERF scoring: `scores[task][skill]`, the
/// assignment, each task on the skill it trained, and each task's fresh validation before
/// training; none for a random agent (nothing scored).
fn scores(dir: &Path, tasks: &[String]) -> Result<Option<Value>> {
    if tasks.iter().all(|t| !dir.join(t).join(SCORES_FILE).exists()) {
        return Ok(None);
    }
    let (mut rows, mut assignment, mut fresh) = (Vec::new(), Vec::new(), Vec::new());
    for t in tasks {
        let path = dir.join(t).join(SCORES_FILE);
        let text = common::files::read_text(&path).with_context(|| format!("{}: cannot read", path.display()))?;
        let doc: Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
        match (doc["scores"].get(0), doc["assignment"].get(0)) {
            (Some(s), Some(a)) => {
                rows.push(s.clone());
                assignment.push(a.clone());
                fresh.push(doc["fresh"].get(0).cloned().unwrap_or(Value::Null));
            }
            _ => bail!("{}: no scores for its task", path.display()),
        }
    }
    Ok(Some(json!({ "tasks": tasks, "scores": rows, "assignment": assignment, "fresh": fresh })))
}
