//! TensorBoard event files: a minimal writer of scalar summaries.
//!
//! An event file is a sequence of TFRecords, each holding one serialised
//! `tensorflow.Event` protobuf. A record is
//!
//! ```text
//! u64 length (little-endian) | u32 masked CRC32C of those 8 bytes
//! data (length bytes)        | u32 masked CRC32C of data
//! ```
//!
//! with `masked(crc) = ((crc >> 15) | (crc << 17)) + 0xa282ead8` (wrapping).
//! The first record is an event with `file_version = "brain.Event:2"`; every
//! other one carries a `Summary` of `simple_value` scalars at a step.
//!
//! **Why hand-written.** The only Rust crate that writes event files,
//! `tensorboard-rs` (0.5.9, March 2022), is marked inactive by its author
//! and pulls in `protobuf` 2, `image` and generated code for all of
//! TensorFlow's protos (some 14 MB of dependencies) to write what is, for
//! scalars, four protobuf fields. Those fields are encoded here by hand
//! (below, with their field numbers from TensorFlow's `event.proto` and
//! `summary.proto`); only the CRC32C comes from a crate (`crc32c`, widely
//! used and hardware-accelerated). The format is checked against
//! TensorBoard's own reader in `crates/nsrl/tests/cli_tensorboard.rs`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{ExperimentError, Result};

/// The `file_version` of the first event (what TensorBoard's writers put).
pub const FILE_VERSION: &str = "brain.Event:2";

/// The CRC32C of `data`, masked as TFRecord stores it.
pub fn masked_crc32c(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    // ((crc >> 15) | (crc << 17)) + 0xa282ead8, as TensorFlow's crc32c::Mask.
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// Appends `data` to `out` framed as one TFRecord.
pub fn frame_record(data: &[u8], out: &mut Vec<u8>) {
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
}

// Protobuf wire types.
const VARINT: u8 = 0;
const FIXED64: u8 = 1;
const LEN: u8 = 2;
const FIXED32: u8 = 5;

fn key(out: &mut Vec<u8>, field: u8, wire: u8) {
    // Field numbers here are all < 16: the key is one byte.
    out.push((field << 3) | wire);
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn len_field(out: &mut Vec<u8>, field: u8, bytes: &[u8]) {
    key(out, field, LEN);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// `Event { wall_time = 1 (double), step = 2 (int64) }`, the head of every
/// event.
fn event_head(out: &mut Vec<u8>, wall_time: f64, step: i64) {
    key(out, 1, FIXED64);
    out.extend_from_slice(&wall_time.to_le_bytes());
    if step != 0 {
        key(out, 2, VARINT);
        // int64 is encoded as its two's complement, as an unsigned varint.
        varint(out, step as u64);
    }
}

/// The serialised `Event { wall_time, file_version = 3 }`.
pub fn encode_file_version(wall_time: f64, version: &str) -> Vec<u8> {
    let mut out = Vec::new();
    event_head(&mut out, wall_time, 0);
    len_field(&mut out, 3, version.as_bytes());
    out
}

/// The serialised `Event { wall_time, step, summary = 5 }` where
/// `Summary { value = 1 (repeated): Value { tag = 1, simple_value = 2 (float) } }`,
/// one `Value` per `(tag, value)`.
pub fn encode_scalars(wall_time: f64, step: i64, values: &[(&str, f32)]) -> Vec<u8> {
    let mut summary = Vec::new();
    let mut value = Vec::new();
    for (tag, v) in values {
        value.clear();
        len_field(&mut value, 1, tag.as_bytes());
        key(&mut value, 2, FIXED32);
        value.extend_from_slice(&v.to_le_bytes());
        len_field(&mut summary, 1, &value);
    }
    let mut out = Vec::new();
    event_head(&mut out, wall_time, step);
    len_field(&mut out, 5, &summary);
    out
}

/// Seconds since the Unix epoch (the events' `wall_time`: a timestamp, not a
/// result; 0 if the clock is before 1970).
fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// An event file being written: created empty (an existing file is
/// replaced), its first record the file version; scalars are buffered and
/// reach the file on [`EventWriter::flush`].
#[derive(Debug)]
pub struct EventWriter {
    path: PathBuf,
    file: BufWriter<File>,
    buf: Vec<u8>,
}

impl EventWriter {
    /// Creates (or truncates) the event file at `path` and writes its first
    /// record.
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).map_err(|e| ExperimentError::io(path, e))?;
        let mut w = Self {
            path: path.to_path_buf(),
            file: BufWriter::new(file),
            buf: Vec::new(),
        };
        let data = encode_file_version(now(), FILE_VERSION);
        w.record(&data)?;
        Ok(w)
    }

    fn record(&mut self, data: &[u8]) -> Result<()> {
        self.buf.clear();
        frame_record(data, &mut self.buf);
        self.file
            .write_all(&self.buf)
            .map_err(|e| ExperimentError::io(&self.path, e))
    }

    /// Writes one event holding `values` at `step` (nothing if `values` is
    /// empty).
    pub fn scalars(&mut self, step: i64, values: &[(&str, f32)]) -> Result<()> {
        if values.is_empty() {
            return Ok(());
        }
        let data = encode_scalars(now(), step, values);
        self.record(&data)
    }

    /// Flushes the buffered records to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.file
            .flush()
            .map_err(|e| ExperimentError::io(&self.path, e))
    }
}

/// Reads back an event file this module wrote (CRCs checked): each scalar
/// event as (step, [(tag, value)]); the file-version event is checked and
/// left out. For tests; TensorBoard's own reader checks the real thing.
#[cfg(test)]
pub(crate) fn read_scalars(path: &Path) -> Vec<(i64, Vec<(String, f32)>)> {
    fn varint(b: &[u8], i: &mut usize) -> u64 {
        let mut v = 0u64;
        let mut shift = 0;
        loop {
            let byte = b[*i];
            *i += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte < 0x80 {
                return v;
            }
            shift += 7;
        }
    }
    /// The (field, bytes) of a message's length-delimited and fixed fields;
    /// varints as their 8 little-endian bytes.
    fn fields(b: &[u8]) -> Vec<(u8, Vec<u8>)> {
        let (mut i, mut out) = (0, Vec::new());
        while i < b.len() {
            let k = b[i];
            i += 1;
            let bytes = match k & 7 {
                0 => varint(b, &mut i).to_le_bytes().to_vec(),
                1 => {
                    i += 8;
                    b[i - 8..i].to_vec()
                }
                2 => {
                    let n = varint(b, &mut i) as usize;
                    i += n;
                    b[i - n..i].to_vec()
                }
                5 => {
                    i += 4;
                    b[i - 4..i].to_vec()
                }
                w => panic!("wire type {w}"),
            };
            out.push((k >> 3, bytes));
        }
        out
    }
    let bytes = std::fs::read(path).unwrap();
    let (mut i, mut out, mut first) = (0, Vec::new(), true);
    while i < bytes.len() {
        let len = u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap()) as usize;
        let crc = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
        assert_eq!(crc(i + 8), masked_crc32c(&bytes[i..i + 8]));
        let data = &bytes[i + 12..i + 12 + len];
        assert_eq!(crc(i + 12 + len), masked_crc32c(data));
        i += 16 + len;
        let ev = fields(data);
        if first {
            assert!(ev
                .iter()
                .any(|(f, b)| *f == 3 && b == FILE_VERSION.as_bytes()));
            first = false;
            continue;
        }
        let step = ev
            .iter()
            .find(|(f, _)| *f == 2)
            .map(|(_, b)| i64::from_le_bytes(b[..].try_into().unwrap()))
            .unwrap_or(0);
        let summary = &ev.iter().find(|(f, _)| *f == 5).expect("a summary").1;
        let values = fields(summary)
            .into_iter()
            .map(|(_, v)| {
                let v = fields(&v);
                let tag = String::from_utf8(v[0].1.clone()).unwrap();
                (tag, f32::from_le_bytes(v[1].1[..].try_into().unwrap()))
            })
            .collect();
        out.push((step, values));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_check_value_and_masks_as_tfrecord_does() {
        // The CRC-32C check value (RFC 3720, B.4 and the Castagnoli catalogue).
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        // Masked values as TensorBoard's own reader computes them
        // (tensorboard.compat.tensorflow_stub.pywrap_tensorflow.masked_crc32c).
        assert_eq!(masked_crc32c(b"123456789"), 0xC78A_B0E5);
        // The length field of an empty record, and of a 3-byte one.
        assert_eq!(masked_crc32c(&[0; 8]), 0x0798_0329);
        assert_eq!(masked_crc32c(&3u64.to_le_bytes()), 0x0E49_99B0);
        assert_eq!(masked_crc32c(b"abc"), 0x21F1_576E);
    }

    #[test]
    fn a_scalar_event_encodes_as_protobuf_does() {
        // Event{wall_time: 1.5, step: 300, summary{value{tag:"a/b",
        // simple_value: 2.0}}}, encoded by hand from event.proto.
        let got = encode_scalars(1.5, 300, &[("a/b", 2.0)]);
        let mut want = vec![0x09];
        want.extend_from_slice(&1.5f64.to_le_bytes());
        want.extend_from_slice(&[0x10, 0xAC, 0x02]); // step 300 as a varint
        want.extend_from_slice(&[0x2A, 12]); // summary, 12 bytes
        want.extend_from_slice(&[0x0A, 10]); // value, 10 bytes
        want.extend_from_slice(&[0x0A, 3, b'a', b'/', b'b']); // tag
        want.push(0x15); // simple_value, fixed32
        want.extend_from_slice(&2.0f32.to_le_bytes());
        assert_eq!(got, want);

        let v = encode_file_version(0.0, FILE_VERSION);
        let mut want = vec![0x09, 0, 0, 0, 0, 0, 0, 0, 0, 0x1A, 13];
        want.extend_from_slice(b"brain.Event:2");
        assert_eq!(v, want);
    }

    #[test]
    fn records_are_framed_with_length_and_both_crcs() {
        let mut out = Vec::new();
        frame_record(b"abc", &mut out);
        assert_eq!(out.len(), 8 + 4 + 3 + 4);
        assert_eq!(&out[..8], &3u64.to_le_bytes());
        assert_eq!(
            &out[8..12],
            &masked_crc32c(&3u64.to_le_bytes()).to_le_bytes()
        );
        assert_eq!(&out[12..15], b"abc");
        assert_eq!(&out[15..], &masked_crc32c(b"abc").to_le_bytes());
    }

    #[test]
    fn large_steps_and_many_values_use_multibyte_varints() {
        let mut v = Vec::new();
        varint(&mut v, 10_000_000_000);
        assert_eq!(v, [0x80, 0xC8, 0xAF, 0xA0, 0x25]);
        let tags: Vec<String> = (0..20).map(|i| format!("tag/{i:03}")).collect();
        let values: Vec<(&str, f32)> = tags.iter().map(|t| (t.as_str(), 1.0)).collect();
        let e = encode_scalars(0.0, 1, &values);
        // summary length: 20 values of 2 + (2 + 7 + 5) bytes = 320 > 127.
        let i = 9 + 2;
        assert_eq!(e[i], 0x2A);
        assert_eq!(&e[i + 1..i + 3], &[0xC0, 0x02]);
        assert_eq!(e.len(), i + 3 + 320);
    }

    #[test]
    fn the_writer_starts_with_the_file_version_and_flushes_its_events() {
        let dir = std::env::temp_dir().join(format!("nsrl-tb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("events.out.tfevents.0.test");
        let mut w = EventWriter::create(&p).unwrap();
        w.scalars(7, &[("x", 0.25)]).unwrap();
        w.scalars(8, &[]).unwrap();
        w.flush().unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let first = encode_file_version(0.0, FILE_VERSION).len();
        let second = encode_scalars(0.0, 7, &[("x", 0.25)]).len();
        assert_eq!(bytes.len(), first + 16 + second + 16);
        assert_eq!(
            &bytes[12 + 9..12 + first],
            &encode_file_version(0.0, FILE_VERSION)[9..]
        );
        // Created again, the file starts afresh.
        drop(w);
        let mut w = EventWriter::create(&p).unwrap();
        w.flush().unwrap();
        assert_eq!(std::fs::read(&p).unwrap().len(), first + 16);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
