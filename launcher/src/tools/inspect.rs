//! `launcher inspect RUN_DIR|FILE.mcap`: what a run's MCAP log holds — channels, transitions per
//! actor, time span, episodes, per-skill episode counts and returns, policy-version lag. Reads
//! truncated files leniently (every complete record up to the damage) and says how much it got.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use common::ipc::wire::Transition;
use serde_json::{Value, json};

#[derive(Default)]
pub struct Filters {
    actor: Option<u32>,
    skill: Option<u32>,
    episode: Option<u64>,
}

#[derive(Default)]
struct SkillStats {
    episodes: u64,
    return_sum: f64,
}

pub struct Report {
    json: Value,
    rows: Vec<Transition>,
}

/// Reads a run directory's files as one log (`mcap_log::read_run`), or one file.
fn read(target: &Path) -> Result<(String, common::logs::mcap_log::LogContents)> {
    let contents = match target.is_dir() {
        true => common::logs::mcap_log::read_run(target),
        false => common::logs::mcap_log::read_file(target),
    };
    let files = match target.is_dir() {
        true => common::logs::mcap_log::log_files(target).iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        false => vec![target.display().to_string()],
    };
    Ok((files.join(", "), contents.map_err(|e| anyhow::anyhow!(e))?))
}

pub fn inspect(target: &Path, filters: &Filters) -> Result<Report> {
    let (file, log) = read(target)?;
    let mut per_actor: BTreeMap<u32, u64> = BTreeMap::new();
    let mut skills: BTreeMap<u32, SkillStats> = BTreeMap::new();
    let mut open: BTreeMap<(u32, u32, u64), f64> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    let (mut lag_sum, mut lag_max, mut n, mut episodes) = (0u64, 0u64, 0u64, 0u64);
    let mut rows = Vec::new();
    for &common::logs::mcap_log::Logged { t, learner_version, log_time } in &log.transitions {
        if filters.actor.is_some_and(|a| a != t.actor_id)
            || filters.skill.is_some_and(|z| z != t.skill)
            || filters.episode.is_some_and(|e| e != t.episode_id)
        {
            continue;
        }
        n += 1;
        *per_actor.entry(t.actor_id).or_insert(0) += 1;
        first = first.min(log_time);
        last = last.max(log_time);
        let lag = learner_version.saturating_sub(t.policy_version);
        lag_sum += lag;
        lag_max = lag_max.max(lag);
        let ret = open.entry((t.actor_id, t.env_index, t.episode_id)).or_insert(0.0);
        *ret += t.task_reward as f64;
        if t.terminated != 0 || t.truncated != 0 {
            let ret = open.remove(&(t.actor_id, t.env_index, t.episode_id)).unwrap_or(0.0);
            let s = skills.entry(t.skill).or_default();
            s.episodes += 1;
            s.return_sum += ret;
            episodes += 1;
        }
        rows.push(t);
    }
    let per_skill: BTreeMap<String, Value> = skills
        .iter()
        .map(|(z, s)| {
            (z.to_string(), json!({ "episodes": s.episodes, "mean_return": s.return_sum / s.episodes as f64 }))
        })
        .collect();
    let json = json!({
        "file": file,
        "complete": log.summary.damage.is_empty(),
        "recovered_messages": log.summary.messages,
        "damage": if log.summary.damage.is_empty() { Value::Null } else { json!(log.summary.damage.join("; ")) },
        "channels": log.summary.channels,
        "transitions": n,
        "per_actor": per_actor.iter().map(|(a, c)| (a.to_string(), json!(c))).collect::<BTreeMap<_, _>>(),
        "time_span_s": if n > 0 { (last - first) as f64 / 1e9 } else { 0.0 },
        "episodes_completed": episodes,
        "episodes_open": open.len(),
        "per_skill": per_skill,
        "policy_lag": { "mean": if n > 0 { lag_sum as f64 / n as f64 } else { 0.0 }, "max": lag_max },
        "undecodable": log.summary.foreign,
    });
    Ok(Report { json, rows })
}

impl Report {
    pub fn json(&self) -> &Value {
        &self.json
    }

    pub fn print_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        let j = &self.json;
        writeln!(out, "file: {}", j["file"].as_str().unwrap_or(""))?;
        if j["complete"] == false {
            writeln!(out, "damaged: recovered {} messages before: {}", j["recovered_messages"], j["damage"])?;
        }
        writeln!(out, "channels:")?;
        for (topic, count) in j["channels"].as_object().into_iter().flatten() {
            writeln!(out, "  {topic}: {count} messages")?;
        }
        writeln!(out, "transitions: {} over {:.1} s", j["transitions"], j["time_span_s"].as_f64().unwrap_or(0.0))?;
        if j["undecodable"].as_u64().is_some_and(|n| n > 0) {
            writeln!(
                out,
                "undecodable: {} transition messages skipped (a foreign encoding, or malformed)",
                j["undecodable"]
            )?;
        }
        for (actor, count) in j["per_actor"].as_object().into_iter().flatten() {
            writeln!(out, "  actor {actor}: {count}")?;
        }
        writeln!(out, "episodes: {} completed, {} open", j["episodes_completed"], j["episodes_open"])?;
        for (skill, s) in j["per_skill"].as_object().into_iter().flatten() {
            writeln!(
                out,
                "  skill {skill}: {} episodes, mean return {:.2}",
                s["episodes"],
                s["mean_return"].as_f64().unwrap_or(f64::NAN)
            )?;
        }
        writeln!(
            out,
            "policy-version lag: mean {:.2}, max {}",
            j["policy_lag"]["mean"].as_f64().unwrap_or(0.0),
            j["policy_lag"]["max"]
        )?;
        Ok(())
    }

    /// One CSV row per transition: ids, rewards, flags, versions (not the observations).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let mut text = String::from(
            "actor_id,env_index,episode_id,step,skill,env_reward,task_reward,terminated,truncated,policy_version\n",
        );
        for t in &self.rows {
            text += &format!(
                "{},{},{},{},{},{},{},{},{},{}\n",
                t.actor_id,
                t.env_index,
                t.episode_id,
                t.step,
                t.skill,
                t.env_reward,
                t.task_reward,
                t.terminated,
                t.truncated,
                t.policy_version
            );
        }
        Ok(common::files::write_atomic(path, text.as_bytes())?)
    }
}

/// `launcher inspect`: what a run's MCAP log holds: channels, transitions per actor, episodes,
/// skills, policy lag.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// A run directory or an .mcap file.
    target: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Also write the (filtered) transitions as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    #[arg(long)]
    actor: Option<u32>,
    #[arg(long)]
    skill: Option<u32>,
    #[arg(long)]
    episode: Option<u64>,
}

impl InspectArgs {
    pub fn run(self) -> Result<()> {
        let report = inspect(&self.target, &Filters { actor: self.actor, skill: self.skill, episode: self.episode })?;
        if self.json {
            common::out!("{}", report.json())?;
        } else {
            report.print_text(&mut std::io::stdout().lock()).context("cannot write to stdout")?;
        }
        if let Some(csv) = self.csv {
            report.write_csv(&csv)?;
        }
        if report.json()["complete"] == false {
            common::say!("warning: the MCAP file is truncated; the numbers above cover what was recovered");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An uncompressed, chunked MCAP of two messages: a flipped payload bit keeps its structure
    /// valid, so only the chunk's CRC can tell.
    #[test]
    fn a_chunk_damaged_inside_a_valid_structure_is_damage() {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new().compression(None).create(&mut buf).unwrap();
            let c = w.add_channel(0, "metrics", "json", &BTreeMap::new()).unwrap();
            for (i, text) in ["{\"epoch\":1}", "{\"epoch\":2}"].into_iter().enumerate() {
                let header =
                    mcap::records::MessageHeader { channel_id: c, sequence: i as u32, log_time: 1, publish_time: 1 };
                w.write_to_known_channel(&header, text.as_bytes()).unwrap();
            }
            w.finish().unwrap();
        }
        let bytes = buf.into_inner();
        let path = std::env::temp_dir().join(format!("inspect-crc-{}.mcap", std::process::id()));
        std::fs::write(&path, &bytes).unwrap();
        let log = common::logs::mcap_log::read_file(&path).unwrap();
        assert_eq!((log.metrics.len(), log.summary.damage.len()), (2, 0));
        let at = bytes.windows(11).position(|w| w == b"{\"epoch\":2}").unwrap() + 9;
        let mut damaged = bytes.clone();
        damaged[at] = b'7';
        std::fs::write(&path, &damaged).unwrap();
        let log = common::logs::mcap_log::read_file(&path).unwrap();
        // The reader yields the chunk's messages before it checks the chunk's CRC: the report
        // then says the file is damaged (`complete` false) and why.
        assert_eq!(log.metrics.len(), 2);
        let want = format!("{}: Chunk CRC failed (expected F77F5568, got 8A08A12D)", path.display());
        assert_eq!(log.summary.damage, [want]);
        std::fs::remove_file(&path).unwrap();
    }
}
