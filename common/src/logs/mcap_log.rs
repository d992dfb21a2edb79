//! MCAP log of a run, written by a thread fed through a crossbeam channel so logging stays off the
//! update path.
//!
//! Channels (every message self-describing: any MCAP tool with a protobuf and a JSON decoder, e.g.
//! Foxglove or the PyPI `mcap-protobuf-support`, reads them knowing nothing but the file):
//! - `transitions/actor<A>` (one per actor): one message per transition the learner accepted.
//!   Message encoding `protobuf`, schema `clad.Transition` (encoding `protobuf`: the
//!   FileDescriptorSet of common/proto/clad/transition.proto), arrays of the env's own sizes; at
//!   step 0 also the MuJoCo state the episode started from (`launcher replay`). Channel metadata:
//!   `actor_id` and `env` (the env spec as JSON). log_time = nanoseconds since the Unix epoch at
//!   acceptance.
//! - `metrics`: one JSON object per epoch (message encoding `json`, schema `clad.Metrics`, a JSON
//!   Schema), as in `metrics.jsonl`.
//!
//! Logs written before protobuf (`x-clad-transition-v1`: 976 raw bytes, the first 968 of
//! `wire::Transition` and the learner's version) are still read.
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
use prost::Message;

use crate::ipc::wire::{MAX_ACT, MAX_OBS, MAX_STATE, Transition};
use crate::sim::env::EnvSpec;

/// The protobuf messages generated from common/proto at build time.
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/clad.rs"));
}

/// The FileDescriptorSet of common/proto: the transition channels' schema data.
pub const DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/clad_descriptor_set.bin"));
pub const TRANSITION_SCHEMA: &str = "clad.Transition";
pub const TRANSITION_ENCODING: &str = "protobuf";
pub const METRICS_SCHEMA: &str = "clad.Metrics";
/// The raw-struct encoding of logs written before protobuf, read only.
pub const V1_TRANSITION_ENCODING: &str = "x-clad-transition-v1";
pub const V1_MESSAGE_BYTES: usize = Transition::V1_BYTES + 8;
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
    /// A new file of transitions of `env`, whose first is the run's transition number
    /// `first_transition`.
    pub fn create(path: &Path, first_transition: u64, env: &EnvSpec) -> std::io::Result<Self> {
        let file = crate::files::create(path)?;
        let (tx, rx) = bounded(16 * 1024);
        let env = env.clone();
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || writer_loop(file, rx, first_transition, &env))?;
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

/// The message of one transition: arrays cut to the env's sizes, the reset state at step 0.
pub fn encode_transition(t: &Transition, learner_version: u64, env: &EnvSpec) -> proto::Transition {
    let (o, a) = (crate::sim::env::obs_dim(env), crate::sim::env::act_dim(env.kind));
    let (nq, nv) = crate::sim::env::state_dims(env.kind);
    let start = t.step == 0;
    proto::Transition {
        actor_id: t.actor_id,
        env_index: t.env_index,
        episode_id: t.episode_id,
        step: t.step,
        skill: t.skill,
        obs: t.obs[..o].to_vec(),
        action: t.action[..a].to_vec(),
        next_obs: t.next_obs[..o].to_vec(),
        env_reward: t.env_reward,
        task_reward: t.task_reward,
        terminated: t.terminated != 0,
        truncated: t.truncated != 0,
        policy_version: t.policy_version,
        learner_version,
        reset_qpos: if start { t.reset_state[..nq].to_vec() } else { Vec::new() },
        reset_qvel: if start { t.reset_state[nq..][..nv].to_vec() } else { Vec::new() },
    }
}

/// `encode_transition`'s inverse; None if an array is longer than any env's.
pub fn decode_transition(m: &proto::Transition) -> Option<(Transition, u64)> {
    let state = m.reset_qpos.len() + m.reset_qvel.len();
    if m.obs.len() > MAX_OBS || m.next_obs.len() > MAX_OBS || m.action.len() > MAX_ACT || state > MAX_STATE {
        return None;
    }
    let mut t = Transition {
        actor_id: m.actor_id,
        env_index: m.env_index,
        episode_id: m.episode_id,
        step: m.step,
        skill: m.skill,
        env_reward: m.env_reward,
        task_reward: m.task_reward,
        terminated: m.terminated as u8,
        truncated: m.truncated as u8,
        policy_version: m.policy_version,
        ..Default::default()
    };
    t.obs[..m.obs.len()].copy_from_slice(&m.obs);
    t.action[..m.action.len()].copy_from_slice(&m.action);
    t.next_obs[..m.next_obs.len()].copy_from_slice(&m.next_obs);
    t.reset_state[..m.reset_qpos.len()].copy_from_slice(&m.reset_qpos);
    t.reset_state[m.reset_qpos.len()..state].copy_from_slice(&m.reset_qvel);
    Some((t, m.learner_version))
}

fn writer_loop(file: File, rx: Receiver<Record>, first_transition: u64, env: &EnvSpec) -> Result<u64, String> {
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
    let schema = w.add_schema(TRANSITION_SCHEMA, "protobuf", DESCRIPTOR_SET).map_err(err)?;
    let metrics_schema =
        w.add_schema(METRICS_SCHEMA, "jsonschema", crate::metrics::json_schema().as_bytes()).map_err(err)?;
    let first = ("first_transition".to_string(), first_transition.to_string());
    let env_json = ("env".to_string(), serde_json::to_string(env).map_err(|e| e.to_string())?);
    let metrics = w.add_channel(metrics_schema, "metrics", "json", &BTreeMap::from([first.clone()])).map_err(err)?;
    let mut channels: BTreeMap<u32, u16> = BTreeMap::new();
    let mut sequence = 0u32;
    let mut written = 0u64;
    let mut last_flush = Instant::now();
    let mut payload = Vec::with_capacity(1024);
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
                        let meta = BTreeMap::from([
                            ("actor_id".to_string(), t.actor_id.to_string()),
                            first.clone(),
                            env_json.clone(),
                        ]);
                        let c = w
                            .add_channel(schema, &transition_topic(t.actor_id), TRANSITION_ENCODING, &meta)
                            .map_err(err)?;
                        channels.insert(t.actor_id, c);
                        c
                    }
                };
                payload.clear();
                encode_transition(&t, learner_version, env).encode(&mut payload).map_err(|e| e.to_string())?;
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
    transitions: u64,
    /// Messages handed on, per topic.
    pub channels: BTreeMap<String, u64>,
    /// Transition messages with a foreign encoding or size (skipped).
    pub foreign: u64,
    /// Where reading stopped early (a truncated or damaged file), per file.
    pub damage: Vec<String>,
    /// Messages read, superseded ones included.
    pub messages: u64,
    /// The env the transition channels name (logs from before it was recorded: none).
    pub env: Option<EnvSpec>,
}

/// What one file (or a run's files, merged) holds, collected.
#[derive(Default)]
pub struct LogContents {
    pub transitions: Vec<Logged>,
    /// The metrics messages' JSON text, in order.
    pub metrics: Vec<String>,
    pub summary: LogSummary,
}

/// The longest record a reader takes, inside a chunk or not. A writer's records are far shorter
/// (a chunk holds at most `CHUNK_BYTES`); a length beyond this is damage, and is reported as
/// such before anything is allocated for it.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// The largest log file read: ~40 M transitions of the largest env (a thesis stage logs 1 M).
pub const MAX_LOG_BYTES: u64 = 64 << 30;

/// A message's channel, as its Channel record gave it.
pub type Channel = mcap::records::Channel;

/// What `each_message` hands each message to: its channel, log time and data.
pub type MessageVisitor<'a> = dyn FnMut(&Channel, u64, &[u8]) -> std::ops::ControlFlow<()> + 'a;

/// Hands on every message of the MCAP file in `bytes`, in file order, with its channel and log
/// time, until `f` breaks; an error is where the file stops being readable. Every length the file
/// gives (records, chunks' records, compressed and decompressed sizes) is bounded by
/// `MAX_RECORD_BYTES` before it sizes anything: `mcap::MessageStream` sets no such bound inside a
/// chunk, so a damaged length there would abort the process on its allocation.
pub fn each_message(bytes: &[u8], f: &mut MessageVisitor) -> Result<(), mcap::McapError> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(MAX_RECORD_BYTES);
    let mut reader = LinearReader::new_with_options(options);
    let mut channels: BTreeMap<u16, Channel> = BTreeMap::new();
    let mut at = 0;
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(bytes.len() - at);
                reader.insert(n)[..n].copy_from_slice(&bytes[at..at + n]);
                reader.notify_read(n);
                at += n;
            }
            LinearReadEvent::Record { opcode, data } => match mcap::parse_record(opcode, data)? {
                mcap::records::Record::Channel(c) => {
                    channels.insert(c.id, c);
                }
                mcap::records::Record::Message { header, data } => {
                    let channel = channels
                        .get(&header.channel_id)
                        .ok_or(mcap::McapError::UnknownChannel(header.sequence, header.channel_id))?;
                    if f(channel, header.log_time, &data).is_break() {
                        return Ok(());
                    }
                }
                _ => {}
            },
        }
    }
    Ok(())
}

fn read_bytes(path: &Path, limit: Option<u64>) -> Result<Vec<u8>, McapLogError> {
    let cannot = |reason| McapLogError::Read { path: path.display().to_string(), reason };
    let bytes = match limit {
        Some(limit) => crate::files::read_prefix(path, limit),
        None => crate::files::read_at_most(path, MAX_LOG_BYTES),
    }
    .map_err(cannot)?;
    if bytes.len() < 8 || &bytes[..8] != mcap::MAGIC {
        return Err(McapLogError::NotMcap(path.display().to_string()));
    }
    Ok(bytes)
}

/// The `first_transition` of a file, from its first message (none if it has none readable).
fn first_transition(path: &Path) -> Result<Option<u64>, McapLogError> {
    // The first message is in the first chunk, at most `CHUNK_BYTES` of compressed data.
    let bytes = read_bytes(path, Some(4 * CHUNK_BYTES))?;
    let mut first = None;
    let _ = each_message(&bytes, &mut |channel, _, _| {
        first = channel.metadata.get("first_transition").and_then(|v| v.parse().ok());
        std::ops::ControlFlow::Break(())
    });
    Ok(first)
}

/// A transition message of either encoding; None for another encoding or a malformed message.
/// `scratch` is reused so its arrays are not reallocated per message.
fn decode_message(encoding: &str, data: &[u8], scratch: &mut proto::Transition) -> Option<(Transition, u64)> {
    match encoding {
        TRANSITION_ENCODING => {
            scratch.clear();
            scratch.merge(data).ok()?;
            decode_transition(scratch)
        }
        V1_TRANSITION_ENCODING if data.len() == V1_MESSAGE_BYTES => {
            let (t, v) = data.split_at(Transition::V1_BYTES);
            Some((Transition::from_bytes(t)?, u64::from_le_bytes(v.try_into().ok()?)))
        }
        _ => None,
    }
}

/// The env spec a transition channel names (logs from before it was recorded: none).
pub fn channel_env(metadata: &BTreeMap<String, String>) -> Option<EnvSpec> {
    serde_json::from_str(metadata.get("env")?).ok()
}

/// Hands on the messages of one file: its first `limit` transitions and the epochs up to
/// `max_steps` env steps. A truncated file (a killed writer) yields what precedes the damage,
/// recorded in `damage`; chunk CRCs are checked, so a chunk damaged inside a valid structure
/// counts as damage too.
fn visit_file(path: &Path, limit: u64, max_steps: u64, f: &mut dyn FnMut(Entry)) -> Result<LogSummary, McapLogError> {
    let bytes = read_bytes(path, None)?;
    let mut out = LogSummary::default();
    let mut scratch = proto::Transition::default();
    let read = each_message(&bytes, &mut |channel, log_time, data| {
        use std::ops::ControlFlow::{Break, Continue};
        out.messages += 1;
        let topic = &channel.topic;
        if topic == "metrics" {
            let text = String::from_utf8_lossy(data);
            let steps = serde_json::from_str::<serde_json::Value>(&text).ok().and_then(|v| v["env_steps"].as_u64());
            if steps.unwrap_or(0) <= max_steps {
                *out.channels.entry(topic.clone()).or_insert(0) += 1;
                f(Entry::Metrics(&text));
            }
        } else if topic.starts_with("transitions") {
            let Some((t, learner_version)) = decode_message(&channel.message_encoding, data, &mut scratch) else {
                out.foreign += 1;
                return Continue(());
            };
            if out.transitions == limit {
                // Past what is kept: nothing later is (the epoch that ends at `limit` came before).
                return Break(());
            }
            if out.env.is_none() {
                out.env = channel_env(&channel.metadata);
            }
            let logged = Logged { t, learner_version, log_time };
            out.transitions += 1;
            *out.channels.entry(topic.clone()).or_insert(0) += 1;
            f(Entry::Transition(&logged));
        } else {
            *out.channels.entry(topic.clone()).or_insert(0) += 1;
        }
        Continue(())
    });
    if let Err(e) = read {
        out.damage.push(format!("{}: {e}", path.display()));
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
        out.env = out.env.or(part.env);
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

/// Hands on every readable message of a run directory's files (`visit_run`) or of one file.
pub fn visit_path(path: &Path, f: &mut dyn FnMut(Entry)) -> Result<LogSummary, McapLogError> {
    match path.is_dir() {
        true => visit_run(path, f),
        false => visit_file(path, u64::MAX, u64::MAX, f),
    }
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
    use crate::sim::env::EnvKind;

    fn transition(k: u32) -> Transition {
        let mut t =
            Transition { actor_id: k % 2, step: k, skill: 3, policy_version: 90 + k as u64, ..Default::default() };
        t.obs[16] = k as f32 + 0.25;
        t.next_obs[0] = -(k as f32);
        t.action[5] = 0.5;
        t.action[6] = 9.0; // past half_cheetah's 6 values: not logged
        t.reset_state[0] = 1.5;
        t.reset_state[17] = -2.5;
        t
    }

    #[test]
    fn writes_self_describing_messages_per_actor() {
        let dir = std::env::temp_dir().join(format!("mcap-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mcap");
        let env = EnvSpec::new(EnvKind::HalfCheetah);
        let log = McapLog::create(&path, 0, &env).unwrap();
        for k in 0..5u32 {
            log.transition(&transition(k), 100 + k as u64);
        }
        log.metrics("{\"epoch\":1}".into());
        assert_eq!(log.finish().unwrap(), 5);
        let bytes = std::fs::read(&path).unwrap();
        let mut per_topic = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            *per_topic.entry(m.channel.topic.clone()).or_insert(0) += 1;
            let schema = m.channel.schema.as_ref().unwrap();
            if m.channel.topic.starts_with("transitions") {
                assert_eq!((schema.name.as_str(), schema.encoding.as_str()), ("clad.Transition", "protobuf"));
                assert_eq!(&schema.data[..], DESCRIPTOR_SET);
                assert_eq!(m.channel.message_encoding, "protobuf");
                assert_eq!(channel_env(&m.channel.metadata), Some(env.clone()));
                let p = proto::Transition::decode(&m.data[..]).unwrap();
                let k = p.step;
                assert_eq!((p.obs.len(), p.action.len(), p.next_obs.len()), (17, 6, 17));
                assert_eq!((p.obs[16], p.next_obs[0], p.action[5]), (k as f32 + 0.25, -(k as f32), 0.5));
                assert_eq!((p.learner_version, p.policy_version, p.skill), (100 + k as u64, 90 + k as u64, 3));
                // The reset state at step 0 only: half_cheetah's 9 qpos, then 9 qvel.
                let (qpos, qvel) = if k == 0 { (9, 9) } else { (0, 0) };
                assert_eq!((p.reset_qpos.len(), p.reset_qvel.len()), (qpos, qvel));
                if k == 0 {
                    assert_eq!((p.reset_qpos[0], p.reset_qvel[8]), (1.5, -2.5));
                }
                assert_eq!(m.channel.topic, transition_topic(p.actor_id));
            } else {
                assert_eq!((schema.name.as_str(), schema.encoding.as_str()), ("clad.Metrics", "jsonschema"));
                assert_eq!(m.channel.message_encoding, "json");
            }
        }
        assert_eq!(per_topic["transitions/actor0"], 3);
        assert_eq!(per_topic["transitions/actor1"], 2);
        assert_eq!(per_topic["metrics"], 1);
        // Read back: what the env has, as written.
        let log = read_file(&path).unwrap();
        let mut want = transition(0);
        want.action[6] = 0.0;
        want.reset_state[17] = 0.0; // qvel[8] of half_cheetah sits at index 9 + 8
        want.reset_state[9 + 8] = -2.5;
        assert_eq!(log.transitions[0].t, want);
        assert_eq!(log.transitions[1].t.reset_state, [0.0; MAX_STATE]);
        assert_eq!(log.summary.env, Some(env));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A file in the encoding before protobuf (`x-clad-transition-v1`), written as those versions
    /// wrote it, still reads.
    #[test]
    fn reads_raw_struct_logs() {
        let dir = std::env::temp_dir().join(format!("mcap-log-v1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("transitions.mcap");
        let mut w = mcap::Writer::new(std::io::BufWriter::new(File::create(&path).unwrap())).unwrap();
        let schema = w.add_schema("clad.Transition.v1", "x-clad-c-struct", b"little-endian, 976 bytes").unwrap();
        let meta = BTreeMap::from([("first_transition".to_string(), "0".to_string())]);
        let channel = w.add_channel(schema, "transitions/actor1", V1_TRANSITION_ENCODING, &meta).unwrap();
        for k in 0..3u32 {
            let mut t = transition(k);
            t.actor_id = 1;
            let mut data = t.as_bytes()[..Transition::V1_BYTES].to_vec();
            data.extend_from_slice(&(7 + k as u64).to_le_bytes());
            let header =
                mcap::records::MessageHeader { channel_id: channel, sequence: k, log_time: k as u64, publish_time: 0 };
            w.write_to_known_channel(&header, &data).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let log = read_run(&dir).unwrap();
        assert_eq!(log.transitions.len(), 3);
        let mut want = transition(2);
        want.actor_id = 1;
        want.reset_state = [0.0; MAX_STATE];
        assert_eq!((log.transitions[2].t, log.transitions[2].learner_version), (want, 9));
        assert_eq!((log.summary.foreign, log.summary.env), (0, None));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
