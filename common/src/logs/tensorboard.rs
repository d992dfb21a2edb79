//! TensorBoard event files: what `tensorboard --logdir` and its readers (EventAccumulator, tbparse)
//! show — one scalar per number of metrics.jsonl, step = env steps (CleanRL's `global_step`), and
//! the resolved config as the HParams plugin's session start, so the runs of a sweep compare in
//! its HParams tab.
//!
//! A file is a sequence of records framed as TensorFlow's record writer frames them: the data's
//! length (u64, little-endian), the masked CRC-32C of those 8 bytes, the data (an `Event`
//! protobuf, common/proto/tensorboard/event.proto), the masked CRC-32C of the data. A reader stops
//! at the first damaged record and keeps what came before. The first event names the file
//! version, as TensorBoard's own writers do.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use prost::Message;
use serde_json::{Map, Value};

pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/tensorboard.rs"));
}

use proto::{Event, HParamValue, HParamsPluginData, SessionStartInfo, Summary, SummaryMetadata, event, summary};

/// How TensorBoard finds event files: names that contain this.
pub const FILE_MARK: &str = "events.out.tfevents.";
const FILE_VERSION: &str = "brain.Event:2";
const HPARAMS_TAG: &str = "_hparams_/session_start_info";
const HPARAMS_PLUGIN: &str = "hparams";

/// TensorFlow's CRC mask (`tensorflow/core/lib/hash/crc32c.h`): stored CRCs of data that holds
/// CRCs do not look like CRCs.
fn masked_crc(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One framed record.
pub fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

fn now_secs() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "localhost".into())
}

/// The event files in `dir`, in name order.
pub fn event_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains(FILE_MARK)))
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

/// The scalars of one metrics line: every number but the step itself (`env_steps`), by its name.
pub fn scalars_of(metrics: &Map<String, Value>) -> Vec<(String, f32)> {
    metrics
        .iter()
        .filter(|(k, _)| k.as_str() != "env_steps")
        .filter_map(|(k, v)| Some((k.clone(), v.as_f64()? as f32)))
        .collect()
}

/// A config (any serialisable value) flattened to TensorBoard hyper-parameters: `section.key` →
/// number, string or bool; lists as their JSON text; nulls left out.
pub fn hparams_of(config: &Value) -> Vec<(String, HParamValue)> {
    fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, HParamValue)>) {
        use proto::h_param_value::Kind;
        let kind = match v {
            Value::Object(m) => {
                m.iter().for_each(|(k, v)| flatten(&format!("{prefix}{k}."), v, out));
                return;
            }
            Value::Null => return,
            Value::Bool(b) => Kind::BoolValue(*b),
            Value::Number(n) => Kind::NumberValue(n.as_f64().unwrap_or(f64::NAN)),
            Value::String(s) => Kind::StringValue(s.clone()),
            Value::Array(_) => Kind::StringValue(v.to_string()),
        };
        out.push((prefix.trim_end_matches('.').to_string(), HParamValue { kind: Some(kind) }));
    }
    let mut out = Vec::new();
    flatten("", config, &mut out);
    out
}

/// An open event file of a run.
pub struct EventWriter {
    file: BufWriter<File>,
    path: PathBuf,
}

impl EventWriter {
    /// Writes `dir`'s event file anew — every older one in `dir` removed — from the metrics lines
    /// a run keeps (a resumed run's, cut back to its checkpoint: what TensorBoard shows is then
    /// exactly metrics.jsonl, no point of the part taken again) and its hyper-parameters; later
    /// epochs are appended with `epoch`.
    pub fn rewrite(
        dir: &Path,
        lines: &[Map<String, Value>],
        hparams: &[(String, HParamValue)],
    ) -> std::io::Result<Self> {
        for old in event_files(dir) {
            std::fs::remove_file(old)?;
        }
        let now = now_secs();
        let path = dir.join(format!("{FILE_MARK}{}.{}.{}", now as u64, hostname(), std::process::id()));
        let mut w = EventWriter { file: BufWriter::new(crate::files::create(&path)?), path };
        w.put(&Event { wall_time: now, step: 0, what: Some(event::What::FileVersion(FILE_VERSION.into())) })?;
        let start = SessionStartInfo {
            hparams: hparams.iter().cloned().collect(),
            group_name: String::new(),
            start_time_secs: now,
        };
        let content =
            HParamsPluginData { version: 0, data: Some(proto::h_params_plugin_data::Data::SessionStartInfo(start)) }
                .encode_to_vec();
        let metadata = SummaryMetadata { plugin_data: Some(summary_metadata_plugin(HPARAMS_PLUGIN, content)) };
        let value = summary::Value {
            tag: HPARAMS_TAG.into(),
            metadata: Some(metadata),
            value: Some(summary::value::Value::Tensor(proto::TensorProto {
                dtype: 1,
                tensor_shape: Some(proto::TensorShapeProto {}),
            })),
        };
        w.put(&Event { wall_time: now, step: 0, what: Some(event::What::Summary(Summary { value: vec![value] })) })?;
        // Kept lines keep their spacing in time: each placed its wall-clock distance before now.
        let last = lines.last().and_then(|m| m.get(crate::metrics::WALL_S)?.as_f64()).unwrap_or(0.0);
        for m in lines {
            let at = m.get(crate::metrics::WALL_S).and_then(Value::as_f64).map(|w| now - (last - w)).unwrap_or(now);
            w.scalars(m, at)?;
        }
        w.file.flush()?;
        Ok(w)
    }

    /// Appends an epoch's metrics and flushes, so a TensorBoard watching the run shows it at once.
    pub fn epoch(&mut self, metrics: &Map<String, Value>) -> std::io::Result<()> {
        self.scalars(metrics, now_secs())?;
        self.file.flush()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn scalars(&mut self, m: &Map<String, Value>, wall_time: f64) -> std::io::Result<()> {
        let step = m.get("env_steps").and_then(Value::as_i64).unwrap_or(0);
        let value = scalars_of(m)
            .into_iter()
            .map(|(tag, v)| summary::Value { tag, metadata: None, value: Some(summary::value::Value::SimpleValue(v)) })
            .collect();
        self.put(&Event { wall_time, step, what: Some(event::What::Summary(Summary { value })) })
    }

    fn put(&mut self, e: &Event) -> std::io::Result<()> {
        self.file.write_all(&record(&e.encode_to_vec()))
    }
}

fn summary_metadata_plugin(name: &str, content: Vec<u8>) -> proto::summary_metadata::PluginData {
    proto::summary_metadata::PluginData { plugin_name: name.into(), content }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CRC is the Castagnoli one (its check value) masked as TensorFlow masks it, and a record
    /// is length, its masked CRC, data, the data's masked CRC; PyPI `tensorboard` reads our
    /// files in tests/tests/tensorboard.rs.
    #[test]
    fn records_are_framed_with_masked_crc32c() {
        // CRC-32C check value of "123456789" is 0xE3069283 (the Castagnoli polynomial's).
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        // Masked: rotated right by 15, plus 0xa282ead8 (worked out by hand from 0xE3069283).
        assert_eq!(masked_crc(b"123456789"), 0xC78A_B0E5);
        let r = record(b"abc");
        assert_eq!(r.len(), 8 + 4 + 3 + 4);
        assert_eq!(&r[..8], &3u64.to_le_bytes());
        assert_eq!(&r[12..15], b"abc");
        assert_eq!(&r[15..], &masked_crc(b"abc").to_le_bytes());
    }

    #[test]
    fn scalars_are_the_numbers_but_the_step_and_hparams_flatten_the_config() {
        let m: Map<String, Value> = serde_json::from_str(
            r#"{"epoch":2,"env_steps":2000,"charts/alpha":0.5,"charts/episode_returns":[1,2],"x":null}"#,
        )
        .unwrap();
        assert_eq!(scalars_of(&m), vec![("charts/alpha".to_string(), 0.5), ("epoch".to_string(), 2.0)]);
        let h = hparams_of(&serde_json::json!({"sac": {"lr": 0.001, "hidden": [256, 256]}, "mode": "sac", "t": true}));
        let names: Vec<&str> = h.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(names, ["mode", "sac.hidden", "sac.lr", "t"]);
        use proto::h_param_value::Kind;
        assert_eq!(h[1].1.kind, Some(Kind::StringValue("[256,256]".into())));
        assert_eq!(h[2].1.kind, Some(Kind::NumberValue(0.001)));
    }
}
