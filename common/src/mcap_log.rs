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

enum Record {
    Transition { t: Box<Transition>, learner_version: u64, log_time: u64 },
    Metrics { json: String, log_time: u64 },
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
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let file = File::create(path)?;
        let (tx, rx) = bounded(16 * 1024);
        let thread = std::thread::Builder::new().name("mcap-writer".into()).spawn(move || writer_loop(file, rx))?;
        Ok(McapLog { tx: Some(tx), thread: Some(thread) })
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
    pub fn check(&mut self) -> Result<(), String> {
        if self.thread.as_ref().is_some_and(|t| t.is_finished()) {
            self.close()?;
        }
        Ok(())
    }

    /// Writes everything queued, the summary and the footer; returns the transitions written.
    pub fn finish(mut self) -> Result<u64, String> {
        self.close()
    }

    fn close(&mut self) -> Result<u64, String> {
        drop(self.tx.take());
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| "MCAP writer thread panicked".to_string())?,
            None => Ok(0),
        }
    }
}

impl Drop for McapLog {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

fn writer_loop(file: File, rx: Receiver<Record>) -> Result<u64, String> {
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
    let metrics = w.add_channel(0, "metrics", "json", &BTreeMap::new()).map_err(err)?;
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
                        let meta = BTreeMap::from([("actor_id".to_string(), t.actor_id.to_string())]);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_readable_messages_per_actor() {
        let dir = std::env::temp_dir().join(format!("mcap-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mcap");
        let log = McapLog::create(&path).unwrap();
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
