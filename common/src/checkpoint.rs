//! Checkpoint file: one self-describing, versioned file holding named f32 tensors and a JSON
//! header (config, env spec, counters, optimiser scalars — whatever the writer puts there).
//!
//! Layout: `CLADCKPT` (8 bytes) · format version (u32 LE) · header length (u64 LE) · header
//! (UTF-8 JSON, with `"tensors": [{"name", "len"}, ...]`) · the tensors' f32 LE values in that
//! order · (format 2) the CRC-32 (u32 LE) of every byte before it. Readers check every length
//! against the file's real size before allocating, so a truncated or foreign file is an error,
//! never a panic or a huge allocation, and the checksum, so a flipped bit inside a well-formed file
//! is an error too (format 1 files, which have none, still load). Writes go to a temporary file
//! that is renamed over the target, so a crash never leaves half a checkpoint.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

pub const MAGIC: &[u8; 8] = b"CLADCKPT";
pub const FORMAT_VERSION: u32 = 2;
/// Format 1: the same layout without the checksum.
const UNCHECKED_VERSION: u32 = 1;
const PREFIX: usize = 8 + 4 + 8;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TensorInfo {
    name: String,
    len: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Free-form metadata; `tensors` is added on write and removed on read.
    pub meta: serde_json::Map<String, Value>,
    tensors: Vec<(String, Vec<f32>)>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot read: {reason}")]
    Io { path: String, reason: std::io::Error },
    #[error("{path}: not a checkpoint (no CLADCKPT header)")]
    Foreign { path: String },
    #[error("{path}: checkpoint format version {found}, this build reads {UNCHECKED_VERSION} and {FORMAT_VERSION}")]
    Version { path: String, found: u32 },
    #[error("{path}: truncated or corrupt: {reason}")]
    Corrupt { path: String, reason: String },
    #[error("{path}: {reason}")]
    Mismatch { path: String, reason: String },
}

impl Checkpoint {
    pub fn new() -> Self {
        Checkpoint { meta: serde_json::Map::new(), tensors: Vec::new() }
    }

    pub fn push(&mut self, name: impl Into<String>, data: &[f32]) {
        self.tensors.push((name.into(), data.to_vec()));
    }

    pub fn tensor(&self, name: &str) -> Option<&[f32]> {
        self.tensors.iter().find(|(n, _)| n == name).map(|(_, d)| d.as_slice())
    }

    /// The named tensor, which must have `len` values.
    pub fn tensor_of_len(&self, path: &Path, name: &str, len: usize) -> Result<Vec<f32>, CheckpointError> {
        let mismatch = |reason| CheckpointError::Mismatch { path: path.display().to_string(), reason };
        let t = self.tensor(name).ok_or_else(|| mismatch(format!("no tensor \"{name}\"")))?;
        if t.len() != len {
            return Err(mismatch(format!("tensor \"{name}\" has {} values, this config needs {len}", t.len())));
        }
        Ok(t.to_vec())
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut meta = self.meta.clone();
        let infos: Vec<TensorInfo> =
            self.tensors.iter().map(|(n, d)| TensorInfo { name: n.clone(), len: d.len() }).collect();
        meta.insert("tensors".into(), serde_json::to_value(infos).expect("serialisable"));
        let header = serde_json::to_vec(&meta).expect("serialisable");
        let values: usize = self.tensors.iter().map(|(_, d)| d.len()).sum();
        let mut out = Vec::with_capacity(PREFIX + header.len() + 4 * values);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(&header);
        for (_, d) in &self.tensors {
            for v in d {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, CheckpointError> {
        let name = path.display().to_string();
        let corrupt = |reason: String| CheckpointError::Corrupt { path: name.clone(), reason };
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(CheckpointError::Foreign { path: name.clone() });
        }
        if bytes.len() < PREFIX {
            return Err(corrupt(format!("{} bytes, the header alone needs {PREFIX}", bytes.len())));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        let bytes = match version {
            FORMAT_VERSION => {
                if bytes.len() < PREFIX + 4 {
                    return Err(corrupt(format!("{} bytes, too short for its checksum", bytes.len())));
                }
                let (body, tail) = bytes.split_at(bytes.len() - 4);
                let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
                if crc32fast::hash(body) != stored {
                    return Err(corrupt("checksum mismatch (the file was damaged after it was written)".into()));
                }
                body
            }
            UNCHECKED_VERSION => bytes,
            found => return Err(CheckpointError::Version { path: name.clone(), found }),
        };
        let header_len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
        let rest = (bytes.len() - PREFIX) as u64;
        if header_len > rest {
            return Err(corrupt(format!("header of {header_len} bytes, only {rest} follow")));
        }
        let header_end = PREFIX + header_len as usize;
        let mut meta: serde_json::Map<String, Value> =
            serde_json::from_slice(&bytes[PREFIX..header_end]).map_err(|e| corrupt(format!("header: {e}")))?;
        let infos: Vec<TensorInfo> = serde_json::from_value(meta.remove("tensors").unwrap_or(Value::Null))
            .map_err(|e| corrupt(format!("tensor list: {e}")))?;
        let data = &bytes[header_end..];
        let want = infos.iter().try_fold(0u64, |acc, t| acc.checked_add(t.len as u64)).and_then(|n| n.checked_mul(4));
        match want {
            Some(n) if n == data.len() as u64 => {}
            _ => {
                return Err(corrupt(format!(
                    "tensor list needs more or fewer than the {} data bytes present",
                    data.len()
                )));
            }
        }
        let mut tensors = Vec::with_capacity(infos.len());
        let mut off = 0;
        for t in infos {
            let values = data[off..off + 4 * t.len]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect();
            off += 4 * t.len;
            tensors.push((t.name, values));
        }
        Ok(Checkpoint { meta, tensors })
    }

    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = crate::files::read(path)
            .map_err(|reason| CheckpointError::Io { path: path.display().to_string(), reason })?;
        Self::from_bytes(&bytes, path)
    }

    /// Writes atomically: a temporary file in the same folder, flushed, then renamed over `path`.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        crate::files::write_atomic(path, &self.to_bytes())
    }
}

impl Default for Checkpoint {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut c = Checkpoint::new();
        c.meta.insert("counters".into(), serde_json::json!({"updates": 7}));
        c.push("a", &[1.0, -2.5, 3.25]);
        c.push("b", &[]);
        c.push("c", &[f32::MIN_POSITIVE]);
        c
    }

    #[test]
    fn round_trip_is_exact() {
        let c = sample();
        let back = Checkpoint::from_bytes(&c.to_bytes(), Path::new("x")).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn every_truncation_is_an_error() {
        let bytes = sample().to_bytes();
        for n in 0..bytes.len() {
            let err = Checkpoint::from_bytes(&bytes[..n], Path::new("x.ckpt")).unwrap_err().to_string();
            assert!(err.starts_with("x.ckpt: "), "{err}");
        }
    }

    #[test]
    fn foreign_and_lying_files_are_errors() {
        let err = Checkpoint::from_bytes(b"{\"not\": \"a checkpoint\"}", Path::new("f")).unwrap_err().to_string();
        assert_eq!(err, "f: not a checkpoint (no CLADCKPT header)");
        // A header claiming an enormous tensor must not allocate it.
        let mut c = Checkpoint::new();
        c.push("a", &[1.0]);
        let mut bytes = c.to_bytes();
        let text = String::from_utf8_lossy(&bytes[PREFIX..]).into_owned();
        let lying = text.replace("\"len\":1", "\"len\":9999999999999");
        let header_len = lying.find(']').unwrap() + 2;
        bytes.truncate(PREFIX);
        bytes[8..12].copy_from_slice(&UNCHECKED_VERSION.to_le_bytes()); // no checksum to get past
        bytes[12..20].copy_from_slice(&(header_len as u64).to_le_bytes());
        bytes.extend_from_slice(lying.as_bytes());
        let err = Checkpoint::from_bytes(&bytes, Path::new("f")).unwrap_err().to_string();
        assert!(err.starts_with("f: truncated or corrupt: tensor list needs"), "{err}");
        let mut v3 = sample().to_bytes();
        v3[8] = 3;
        let err = Checkpoint::from_bytes(&v3, Path::new("f")).unwrap_err().to_string();
        assert_eq!(err, "f: checkpoint format version 3, this build reads 1 and 2");
    }

    #[test]
    fn a_flipped_bit_anywhere_is_an_error_and_format_1_still_loads() {
        let bytes = sample().to_bytes();
        for i in 12..bytes.len() {
            for bit in [0, 7] {
                let mut damaged = bytes.clone();
                damaged[i] ^= 1 << bit;
                let err = Checkpoint::from_bytes(&damaged, Path::new("d")).unwrap_err().to_string();
                assert!(err.starts_with("d: "), "byte {i}: {err}");
            }
        }
        let last_value = bytes.len() - 5;
        let mut value = bytes.clone();
        value[last_value] ^= 1; // a tensor value: the structure stays valid
        let err = Checkpoint::from_bytes(&value, Path::new("d")).unwrap_err().to_string();
        assert_eq!(err, "d: truncated or corrupt: checksum mismatch (the file was damaged after it was written)");
        // The same checkpoint in format 1: no checksum, same contents.
        let mut v1 = bytes[..bytes.len() - 4].to_vec();
        v1[8..12].copy_from_slice(&UNCHECKED_VERSION.to_le_bytes());
        assert_eq!(Checkpoint::from_bytes(&v1, Path::new("v1")).unwrap(), sample());
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp_file() {
        let dir = std::env::temp_dir().join(format!("ckpt-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.ckpt");
        sample().write(&path).unwrap();
        let mut c2 = sample();
        c2.push("d", &[4.0]);
        c2.write(&path).unwrap();
        assert_eq!(Checkpoint::read(&path).unwrap(), c2);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
