//! MCAP log of a run, written by a thread fed through a crossbeam channel so logging stays off the
//! update path.
//!
//! Channels:
//! - `transitions/actor<A>` (one per actor): one message per transition the learner accepted.
//!   Schema `clad.Transition.v1`, message encoding `x-clad-transition-v1`: the 968 bytes of
//!   `wire::Transition` (`#[repr(C)]`, little-endian) followed by a u64 LE, the learner's policy
//!   version when it accepted the transition (lag = that − `policy_version`). Field offsets:
//!   actor_id u32 @0, env_index u32 @4, episode_id u64 @8, step u32 @16, skill u32 @20,
//!   obs f32[111] @24, action f32[8] @468, next_obs f32[111] @500, env_reward f32 @944,
//!   task_reward f32 @948, terminated u8 @952, truncated u8 @953, policy_version u64 @960,
//!   learner_version u64 @968. Only the first obs_dim / act_dim values of the arrays are used.
//!   log_time = nanoseconds since the Unix epoch at acceptance.
//! - `metrics`: one JSON object per epoch (message encoding `json`), as in `metrics.jsonl`.
//!
//! Every channel's metadata has `first_transition`: the run's count of transitions before this
//! file's first one. A resumed run writes a new file per incarnation (`transitions.mcap`, then
//! `transitions.1.mcap`, ...), starting at its checkpoint's count; what an earlier file holds
//! beyond the next file's `first_transition` (transitions, and epochs past that count) was taken
//! after the checkpoint the run resumed from and is superseded. `read_run` applies this rule.
//!
//! Chunks are zstd-compressed on the writer thread alone (no compression thread pool), at most
//! `CHUNK_BYTES` each, and closed at least every `FLUSH_EVERY`, so a killed process leaves every
//! completed chunk readable.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crossbeam::channel::{Receiver, RecvTimeoutError, Sender, bounded};

use crate::wire::Transition;

pub const TRANSITION_SCHEMA: &str = "clad.Transition.v1";
pub const TRANSITION_ENCODING: &str = "x-clad-transition-v1";
pub const TRANSITION_MESSAGE_BYTES: usize = std::mem::size_of::<Transition>() + 8;
/// The schema record's data: the layout, for readers that have nothing but the file.
pub const TRANSITION_LAYOUT: &str = "little-endian, 976 bytes: actor_id u32 @0, env_index u32 @4, \
episode_id u64 @8, step u32 @16, skill u32 @20, obs f32[111] @24, action f32[8] @468, \
next_obs f32[111] @500, env_reward f32 @944, task_reward f32 @948, terminated u8 @952, \
truncated u8 @953, pad u8[6] @954, policy_version u64 @960, learner_version u64 @968";
pub const CHUNK_BYTES: u64 = 512 * 1024;
pub const FLUSH_EVERY: Duration = Duration::from_secs(2);

pub fn transition_topic(actor_id: u32) -> String {
    format!("transitions/actor{actor_id}")
}

/// What can go wrong with a run's MCAP log.
#[derive(Debug, thiserror::Error)]
pub enum McapLogError {
    #[error("{path}: cannot read: {reason}")]
    Read { path: String, reason: std::io::Error },
    #[error("{0}: not an MCAP file")]
    NotMcap(String),
    #[error("{0}: no MCAP log (transitions.mcap)")]
    NoLog(String),
    /// The writer thread stopped: its error (e.g. a full disk) with its causes.
    #[error("{0}")]
    Writer(String),
}

enum Record {
    Transition {
        t: Box<Transition>,
        learner_version: u64,
        log_time: u64,
    },
    Metrics {
        json: String,
        log_time: u64,
    },
    /// Write everything before it to the file, then answer.
    Sync(Sender<()>),
}

/// Handle of the writer thread. Dropping it without `finish` still closes the file properly.
pub struct McapLog {
    tx: Option<Sender<Record>>,
    thread: Option<JoinHandle<Result<u64, String>>>,
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

impl McapLog {
    /// A new file whose first transition is the run's transition number `first_transition`.
    pub fn create(path: &Path, first_transition: u64) -> std::io::Result<Self> {
        let file = File::create(path)?;
        let (tx, rx) = bounded(16 * 1024);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || writer_loop(file, rx, first_transition))?;
        Ok(McapLog { tx: Some(tx), thread: Some(thread) })
    }

    /// Returns once everything queued so far is in the file (the open chunk closed and written):
    /// a checkpoint taken after it can rebuild its replay from the file, whatever kills the run.
    pub fn sync(&mut self) -> Result<(), McapLogError> {
        let (done_tx, done_rx) = bounded(1);
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(Record::Sync(done_tx)).is_ok());
        if sent && done_rx.recv().is_ok() {
            return Ok(());
        }
        self.close().and(Err(McapLogError::Writer("the MCAP writer stopped".into())))
    }

    /// Queues one accepted transition (blocks only if the writer is 16 k records behind).
    pub fn transition(&self, t: &Transition, learner_version: u64) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Record::Transition { t: Box::new(*t), learner_version, log_time: now_ns() });
        }
    }

    pub fn metrics(&self, json: String) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Record::Metrics { json, log_time: now_ns() });
        }
    }

    /// The writer's error if it has stopped early (e.g. the disk is full); the log is then closed.
    pub fn check(&mut self) -> Result<(), McapLogError> {
        if self.thread.as_ref().is_some_and(|t| t.is_finished()) {
            self.close()?;
        }
        Ok(())
    }

    /// Writes everything queued, the summary and the footer; returns the transitions written.
    pub fn finish(mut self) -> Result<u64, McapLogError> {
        self.close()
    }

    fn close(&mut self) -> Result<u64, McapLogError> {
        drop(self.tx.take());
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| "MCAP writer thread panicked".to_string())
                .and_then(|r| r)
                .map_err(McapLogError::Writer),
            None => Ok(0),
        }
    }
}

impl Drop for McapLog {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

fn writer_loop(file: File, rx: Receiver<Record>, first_transition: u64) -> Result<u64, String> {
    // The mcap crate's I/O error hides its cause (e.g. ENOSPC) in `source()`: name it.
    let err = |e: mcap::McapError| {
        let mut text = e.to_string();
        let mut cause = std::error::Error::source(&e);
        while let Some(c) = cause {
            text = format!("{text}: {c}");
            cause = c.source();
        }
        text
    };
    let options = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(CHUNK_BYTES))
        .library("clad");
    let mut w = options.create(file).map_err(err)?;
    let schema = w.add_schema(TRANSITION_SCHEMA, "x-clad-c-struct", TRANSITION_LAYOUT.as_bytes()).map_err(err)?;
    let first = ("first_transition".to_string(), first_transition.to_string());
    let metrics = w.add_channel(0, "metrics", "json", &BTreeMap::from([first.clone()])).map_err(err)?;
    let mut channels: BTreeMap<u32, u16> = BTreeMap::new();
    let mut sequence = 0u32;
    let mut written = 0u64;
    let mut last_flush = Instant::now();
    let mut payload = Vec::with_capacity(TRANSITION_MESSAGE_BYTES);
    loop {
        let record = match rx.recv_timeout(FLUSH_EVERY) {
            Ok(r) => Some(r),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        match record {
            Some(Record::Transition { t, learner_version, log_time }) => {
                let channel = match channels.get(&t.actor_id) {
                    Some(c) => *c,
                    None => {
                        let meta = BTreeMap::from([("actor_id".to_string(), t.actor_id.to_string()), first.clone()]);
                        let c = w
                            .add_channel(schema, &transition_topic(t.actor_id), TRANSITION_ENCODING, &meta)
                            .map_err(err)?;
                        channels.insert(t.actor_id, c);
                        c
                    }
                };
                payload.clear();
                payload.extend_from_slice(t.as_bytes());
                payload.extend_from_slice(&learner_version.to_le_bytes());
                sequence = sequence.wrapping_add(1);
                let header =
                    mcap::records::MessageHeader { channel_id: channel, sequence, log_time, publish_time: log_time };
                w.write_to_known_channel(&header, &payload).map_err(err)?;
                written += 1;
            }
            Some(Record::Metrics { json, log_time }) => {
                sequence = sequence.wrapping_add(1);
                let header =
                    mcap::records::MessageHeader { channel_id: metrics, sequence, log_time, publish_time: log_time };
                w.write_to_known_channel(&header, json.as_bytes()).map_err(err)?;
            }
            Some(Record::Sync(done)) => {
                w.flush().map_err(err)?;
                last_flush = Instant::now();
                let _ = done.send(());
            }
            None => {}
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            w.flush().map_err(err)?;
            last_flush = Instant::now();
        }
    }
    w.finish().map_err(err)?;
    Ok(written)
}

/// The log file of a run's incarnation `k` (0: the first run, k: its k-th resume).
pub fn log_file(dir: &Path, incarnation: u32) -> std::path::PathBuf {
    match incarnation {
        0 => dir.join("transitions.mcap"),
        k => dir.join(format!("transitions.{k}.mcap")),
    }
}

/// The log files of a run directory, in incarnation order (stops at the first missing one).
pub fn log_files(dir: &Path) -> Vec<std::path::PathBuf> {
    (0..).map(|k| log_file(dir, k)).take_while(|p| p.exists()).collect()
}

/// One transition message: the transition and the learner's policy version at acceptance.
#[derive(Clone, Copy, Debug)]
pub struct Logged {
    pub t: Transition,
    pub learner_version: u64,
    pub log_time: u64,
}

/// A message a reader hands on.
pub enum Entry<'a> {
    Transition(&'a Logged),
    /// An epoch's metrics, JSON text.
    Metrics(&'a str),
}

/// What reading a log saw besides the messages it handed on.
#[derive(Default)]
pub struct LogSummary {
    /// Transitions handed on.
    pub transitions: u64,
    /// Messages handed on, per topic.
    pub channels: BTreeMap<String, u64>,
    /// Transition messages with a foreign encoding or size (skipped).
    pub foreign: u64,
    /// Where reading stopped early (a truncated or damaged file), per file.
    pub damage: Vec<String>,
    /// Messages read, superseded ones included.
    pub messages: u64,
}

/// What one file (or a run's files, merged) holds, collected.
#[derive(Default)]
pub struct LogContents {
    pub transitions: Vec<Logged>,
    /// The metrics messages' JSON text, in order.
    pub metrics: Vec<String>,
    pub summary: LogSummary,
}

fn open_stream(bytes: &[u8]) -> Result<mcap::MessageStream<'_>, mcap::McapError> {
    let options = mcap::read::Options::IgnoreEndMagic | mcap::read::Options::ValidateChunkCrcs;
    mcap::MessageStream::new_with_options(bytes, options)
}

fn read_bytes(path: &Path, limit: Option<u64>) -> Result<Vec<u8>, McapLogError> {
    use std::io::Read;
    let cannot = |reason| McapLogError::Read { path: path.display().to_string(), reason };
    let mut bytes = Vec::new();
    let file = File::open(path).map_err(cannot)?;
    file.take(limit.unwrap_or(u64::MAX)).read_to_end(&mut bytes).map_err(cannot)?;
    if bytes.len() < 8 || &bytes[..8] != mcap::MAGIC {
        return Err(McapLogError::NotMcap(path.display().to_string()));
    }
    Ok(bytes)
}

/// The `first_transition` of a file, from its first message (none if it has none readable).
fn first_transition(path: &Path) -> Result<Option<u64>, McapLogError> {
    // The first message is in the first chunk, at most `CHUNK_BYTES` of compressed data.
    let bytes = read_bytes(path, Some(4 * CHUNK_BYTES))?;
    let first = open_stream(&bytes).ok().and_then(|mut s| s.next()).and_then(|m| m.ok());
    Ok(first.and_then(|m| m.channel.metadata.get("first_transition").and_then(|v| v.parse().ok())))
}

/// Hands on the messages of one file: its first `limit` transitions and the epochs up to
/// `max_steps` env steps. A truncated file (a killed writer) yields what precedes the damage,
/// recorded in `damage`; chunk CRCs are checked, so a chunk damaged inside a valid structure
/// counts as damage too.
fn visit_file(path: &Path, limit: u64, max_steps: u64, f: &mut dyn FnMut(Entry)) -> Result<LogSummary, McapLogError> {
    let bytes = read_bytes(path, None)?;
    let mut out = LogSummary::default();
    let stream = match open_stream(&bytes) {
        Ok(s) => s,
        Err(e) => {
            out.damage.push(format!("{}: {e}", path.display()));
            return Ok(out);
        }
    };
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                out.damage.push(format!("{}: {e}", path.display()));
                break;
            }
        };
        out.messages += 1;
        let topic = &m.channel.topic;
        if topic == "metrics" {
            let text = String::from_utf8_lossy(&m.data);
            let steps = serde_json::from_str::<serde_json::Value>(&text).ok().and_then(|v| v["env_steps"].as_u64());
            if steps.unwrap_or(0) <= max_steps {
                *out.channels.entry(topic.clone()).or_insert(0) += 1;
                f(Entry::Metrics(&text));
            }
        } else if topic.starts_with("transitions") {
            if m.channel.message_encoding != TRANSITION_ENCODING || m.data.len() != TRANSITION_MESSAGE_BYTES {
                out.foreign += 1;
                continue;
            }
            if out.transitions == limit {
                // Past what is kept: nothing later is (the epoch that ends at `limit` came before).
                break;
            }
            let (t, v) = m.data.split_at(TRANSITION_MESSAGE_BYTES - 8);
            let logged = Logged {
                t: Transition::from_bytes(t).expect("length checked"),
                learner_version: u64::from_le_bytes(v.try_into().expect("8 bytes")),
                log_time: m.log_time,
            };
            out.transitions += 1;
            *out.channels.entry(topic.clone()).or_insert(0) += 1;
            f(Entry::Transition(&logged));
        } else {
            *out.channels.entry(topic.clone()).or_insert(0) += 1;
        }
    }
    Ok(out)
}

/// Hands on a run's files as one log: each file's transitions up to the first of a later file,
/// and its epochs up to that count (`env_steps` in the metrics); what a killed incarnation took
/// after the checkpoint a later one resumed from is left out. A damaged end of a file counts only
/// where it cut what is kept.
pub fn visit_run(dir: &Path, f: &mut dyn FnMut(Entry)) -> Result<LogSummary, McapLogError> {
    let files = log_files(dir);
    if files.is_empty() {
        return Err(McapLogError::NoLog(dir.display().to_string()));
    }
    let firsts = files.iter().map(|p| first_transition(p)).collect::<Result<Vec<_>, _>>()?;
    let mut out = LogSummary::default();
    for (i, path) in files.iter().enumerate() {
        let Some(first) = firsts[i] else { continue };
        let end = firsts[i + 1..].iter().flatten().copied().min().unwrap_or(u64::MAX);
        let limit = end.saturating_sub(first);
        let part = visit_file(path, limit, end, f)?;
        for (topic, n) in part.channels {
            *out.channels.entry(topic).or_insert(0) += n;
        }
        if i + 1 == files.len() || part.transitions < limit {
            out.damage.extend(part.damage);
        }
        out.transitions += part.transitions;
        out.foreign += part.foreign;
        out.messages += part.messages;
    }
    Ok(out)
}

fn collect(
    visit: impl FnOnce(&mut dyn FnMut(Entry)) -> Result<LogSummary, McapLogError>,
) -> Result<LogContents, McapLogError> {
    let (mut transitions, mut metrics) = (Vec::new(), Vec::new());
    let summary = visit(&mut |e| match e {
        Entry::Transition(l) => transitions.push(*l),
        Entry::Metrics(m) => metrics.push(m.to_string()),
    })?;
    Ok(LogContents { transitions, metrics, summary })
}

/// Every readable message of one file.
pub fn read_file(path: &Path) -> Result<LogContents, McapLogError> {
    collect(|f| visit_file(path, u64::MAX, u64::MAX, f))
}

/// A run's files read as one log (`visit_run`).
pub fn read_run(dir: &Path) -> Result<LogContents, McapLogError> {
    collect(|f| visit_run(dir, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_readable_messages_per_actor() {
        let dir = std::env::temp_dir().join(format!("mcap-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mcap");
        let log = McapLog::create(&path, 0).unwrap();
        for k in 0..5u32 {
            let t = Transition { actor_id: k % 2, step: k, ..Default::default() };
            log.transition(&t, 100 + k as u64);
        }
        log.metrics("{\"epoch\":1}".into());
        assert_eq!(log.finish().unwrap(), 5);
        let bytes = std::fs::read(&path).unwrap();
        let mut per_topic = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            *per_topic.entry(m.channel.topic.clone()).or_insert(0) += 1;
            if m.channel.topic.starts_with("transitions") {
                assert_eq!(m.data.len(), TRANSITION_MESSAGE_BYTES);
                let t = Transition::from_bytes(&m.data[..968]).unwrap();
                let v = u64::from_le_bytes(m.data[968..].try_into().unwrap());
                assert_eq!(v, 100 + t.step as u64);
                assert_eq!(m.channel.topic, transition_topic(t.actor_id));
            }
        }
        assert_eq!(per_topic["transitions/actor0"], 3);
        assert_eq!(per_topic["transitions/actor1"], 2);
        assert_eq!(per_topic["metrics"], 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
