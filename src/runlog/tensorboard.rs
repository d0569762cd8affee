//! A minimal TensorBoard event-file writer: scalar summaries only, written as TFRecords of
//! `tensorflow.Event` protobufs (hand-encoded; the two messages need five fields), so
//! `tensorboard --logdir runs/` opens a run with no extra dependency.
//!
//! Record framing: `u64 length (LE) · masked CRC-32C of the length · data · masked CRC-32C of data`,
//! with `mask(c) = ((c >> 15) | (c << 17)) + 0xa282ead8`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::proto::{bytes_field as field_bytes, varint};

/// CRC-32C (Castagnoli), bitwise-reflected table.
fn crc32c(data: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0x82f6_3b78 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    });
    let mut c = !0u32;
    for &b in data {
        c = t[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

/// `Event { wall_time = 1 (double), step = 2 (int64), file_version = 3 | summary = 5 }`.
fn event(wall_time: f64, step: i64, body: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut e = Vec::new();
    e.push((1 << 3) | 1);
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(2 << 3);
    varint(step as u64, &mut e);
    body(&mut e);
    e
}

/// Splits an event file into its records: `(step, bytes of the whole record)` in file order. A
/// record whose framing or checksums do not hold (the tail of a killed writer) ends the list.
pub fn records(bytes: &[u8]) -> Vec<(i64, &[u8])> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 12 <= bytes.len() {
        let len_bytes = &bytes[at..at + 8];
        let len = u64::from_le_bytes(len_bytes.try_into().expect("8 bytes"));
        let crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().expect("4 bytes"));
        if crc != masked_crc(len_bytes) || len > (bytes.len() - at - 12) as u64 {
            break;
        }
        let len = len as usize;
        let Some(end) = (at + 12 + len).checked_add(4).filter(|e| *e <= bytes.len()) else {
            break;
        };
        let data = &bytes[at + 12..at + 12 + len];
        let crc = u32::from_le_bytes(bytes[end - 4..end].try_into().expect("4 bytes"));
        if crc != masked_crc(data) {
            break;
        }
        out.push((event_step(data).unwrap_or(0), &bytes[at..end]));
        at = end;
    }
    out
}

/// The `step` (field 2) of an encoded `Event`, if the message parses.
fn event_step(mut data: &[u8]) -> Option<i64> {
    fn read_varint(data: &mut &[u8]) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let (&b, rest) = data.split_first()?;
            *data = rest;
            v |= ((b & 0x7f) as u64) << shift;
            if b & 0x80 == 0 {
                return Some(v);
            }
        }
        None
    }
    while !data.is_empty() {
        let key = read_varint(&mut data)?;
        let skip = match key & 7 {
            0 => {
                let v = read_varint(&mut data)?;
                if key >> 3 == 2 {
                    return Some(v as i64);
                }
                0
            }
            1 => 8,
            2 => read_varint(&mut data)? as usize,
            5 => 4,
            _ => return None,
        };
        data = data.get(skip..)?;
    }
    None
}

/// One hyper-parameter's value for [`EventWriter::hparams`].
#[derive(Clone, Debug, PartialEq)]
pub enum HParam {
    /// A number.
    Number(f64),
    /// Text (arrays are written as their TOML text).
    Text(String),
    /// A flag.
    Bool(bool),
}

/// Every scalar of a TOML table as a hyper-parameter named by its dotted key (arrays as text;
/// arrays of tables, such as the formation's followers, left out).
pub fn hparams_of(table: &toml::Table) -> Vec<(String, HParam)> {
    fn walk(t: &toml::Table, prefix: &str, out: &mut Vec<(String, HParam)>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(t, &key, out),
                toml::Value::Integer(i) => out.push((key, HParam::Number(*i as f64))),
                toml::Value::Float(x) => out.push((key, HParam::Number(*x))),
                toml::Value::Boolean(b) => out.push((key, HParam::Bool(*b))),
                toml::Value::String(s) => out.push((key, HParam::Text(s.clone()))),
                toml::Value::Array(a) if a.iter().all(|x| !x.is_table()) => {
                    out.push((key, HParam::Text(v.to_string())))
                }
                _ => {}
            }
        }
    }
    let mut out = Vec::new();
    walk(table, "", &mut out);
    out
}

/// Appends scalar summaries to one `events.out.tfevents.*` file.
pub struct EventWriter {
    out: BufWriter<File>,
}

impl EventWriter {
    /// Creates the event file in `dir` and writes the file-version header.
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        // Never over an existing file: a resumed run (even in the same second and process)
        // writes a new one beside the earlier ones.
        let base = format!(
            "events.out.tfevents.{}.shoal.{}",
            now.as_secs(),
            std::process::id()
        );
        let mut k = 0;
        let file = loop {
            let name = if k == 0 {
                base.clone()
            } else {
                format!("{base}.{k}")
            };
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(dir.join(name))
            {
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 1000 => k += 1,
                r => break r?,
            }
        };
        let mut w = EventWriter {
            out: BufWriter::new(file),
        };
        let header = event(now.as_secs_f64(), 0, |e| {
            field_bytes(3, b"brain.Event:2", e)
        });
        w.record(&header)?;
        Ok(w)
    }

    fn record(&mut self, data: &[u8]) -> std::io::Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        self.out.write_all(&len)?;
        self.out.write_all(&masked_crc(&len).to_le_bytes())?;
        self.out.write_all(data)?;
        self.out.write_all(&masked_crc(data).to_le_bytes())
    }

    /// Writes `tag = value` at `step`: `Summary { value = 1: Value { tag = 1, simple_value = 2 } }`.
    pub fn scalar(&mut self, tag: &str, step: u64, value: f32) -> std::io::Result<()> {
        let mut v = Vec::new();
        field_bytes(1, tag.as_bytes(), &mut v);
        v.push((2 << 3) | 5);
        v.extend_from_slice(&value.to_le_bytes());
        self.value(step, &v)
    }

    /// Writes `text` (Markdown) under `tag` at `step` for TensorBoard's text plugin:
    /// `Summary.Value { tag, metadata { plugin_data { plugin_name = "text" } }, tensor {
    /// dtype = DT_STRING, tensor_shape { dim { size = 1 } }, string_val } }`.
    pub fn text(&mut self, tag: &str, step: u64, text: &str) -> std::io::Result<()> {
        let mut plugin = Vec::new();
        field_bytes(1, b"text", &mut plugin);
        let mut meta = Vec::new();
        field_bytes(1, &plugin, &mut meta);
        let mut dim = Vec::new();
        crate::proto::int_field(1, 1, &mut dim);
        let mut shape = Vec::new();
        field_bytes(2, &dim, &mut shape);
        let mut tensor = Vec::new();
        crate::proto::int_field(1, 7, &mut tensor); // DT_STRING
        field_bytes(2, &shape, &mut tensor);
        field_bytes(8, text.as_bytes(), &mut tensor);
        let mut v = Vec::new();
        field_bytes(1, tag.as_bytes(), &mut v);
        field_bytes(8, &tensor, &mut v);
        field_bytes(9, &meta, &mut v);
        self.value(step, &v)
    }

    /// Writes the run's hyper-parameters for TensorBoard's HParams dashboard: one
    /// `_hparams_/session_start_info` value whose metadata carries `HParamsPluginData { version = 0,
    /// session_start_info { hparams = { name → google.protobuf.Value }, start_time_secs } }`.
    pub fn hparams(&mut self, step: u64, values: &[(String, HParam)]) -> std::io::Result<()> {
        use crate::proto::int_field;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let mut start = Vec::new();
        for (name, v) in values {
            let mut value = Vec::new(); // google.protobuf.Value
            match v {
                HParam::Number(x) => {
                    value.push((2 << 3) | 1);
                    value.extend_from_slice(&x.to_le_bytes());
                }
                HParam::Text(s) => field_bytes(3, s.as_bytes(), &mut value),
                HParam::Bool(b) => int_field(4, *b as i64, &mut value),
            }
            let mut entry = Vec::new();
            field_bytes(1, name.as_bytes(), &mut entry);
            field_bytes(2, &value, &mut entry);
            field_bytes(1, &entry, &mut start);
        }
        start.push((5 << 3) | 1);
        start.extend_from_slice(&now.as_secs_f64().to_le_bytes());
        let mut data = Vec::new();
        int_field(1, 0, &mut data);
        field_bytes(3, &start, &mut data);
        let mut plugin = Vec::new();
        field_bytes(1, b"hparams", &mut plugin);
        field_bytes(2, &data, &mut plugin);
        let mut meta = Vec::new();
        field_bytes(1, &plugin, &mut meta);
        let mut v = Vec::new();
        field_bytes(1, b"_hparams_/session_start_info", &mut v);
        // The plugin's NULL_TENSOR: DT_FLOAT with one empty dimension.
        field_bytes(8, &[0x08, 0x01, 0x12, 0x02, 0x12, 0x00], &mut v);
        field_bytes(9, &meta, &mut v);
        self.value(step, &v)
    }

    /// Writes one encoded `Summary.Value` as an event at `step`.
    fn value(&mut self, step: u64, value: &[u8]) -> std::io::Result<()> {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let mut summary = Vec::new();
        field_bytes(1, value, &mut summary);
        let e = event(now.as_secs_f64(), step as i64, |e| {
            field_bytes(5, &summary, e)
        });
        self.record(&e)
    }

    /// Flushes buffered records to disk.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    //! The framing must be what TensorBoard's reader checks: CRC-32C known answers and a record
    //! that parses back.
    use super::*;

    /// The bytes of a fresh event file after `f` wrote to it.
    fn written(tag: &str, f: impl FnOnce(&mut EventWriter)) -> Vec<u8> {
        let dir = std::env::temp_dir().join(format!("shoal-tb-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        {
            let mut w = EventWriter::create(&dir).unwrap();
            f(&mut w);
            w.flush().unwrap();
        }
        let file = std::fs::read_dir(&dir)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let bytes = std::fs::read(file).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        bytes
    }

    #[test]
    fn hyper_parameters_are_every_scalar_of_the_config_by_dotted_key() {
        let table: toml::Table = crate::config::Config::default().to_toml().parse().unwrap();
        let h = hparams_of(&table);
        let get = |k: &str| h.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
        assert_eq!(get("train.td3.actor_lr"), Some(HParam::Number(1e-3)));
        assert_eq!(get("observation"), Some(HParam::Text("paper".into())));
        assert_eq!(get("env.collision_ends_episode"), Some(HParam::Bool(true)));
        assert_eq!(
            get("train.td3.hidden"),
            Some(HParam::Text("[400, 300]".into()))
        );
        assert!(
            get("formation.followers").is_none(),
            "arrays of tables are left out"
        );
        let bytes = written("hp", |w| w.hparams(0, &h).unwrap());
        let recs = records(&bytes);
        assert_eq!(
            recs.len(),
            2,
            "header and the hparams record, framing intact"
        );
        let rec = recs[1].1;
        for needle in [
            &b"_hparams_/session_start_info"[..],
            b"hparams",
            b"train.td3.actor_lr",
        ] {
            assert!(rec.windows(needle.len()).any(|w| w == needle));
        }
    }

    #[test]
    fn crc32c_known_answers() {
        // RFC 3720 test vectors.
        assert_eq!(crc32c(b""), 0);
        assert_eq!(crc32c(&[0u8; 32]), 0x8a91_36aa);
        assert_eq!(crc32c(&[0xffu8; 32]), 0x62a8_ab43);
        assert_eq!(crc32c(b"123456789"), 0xe306_9283);
    }

    #[test]
    fn records_frame_and_checksum_their_payload() {
        let bytes = written("scalar", |w| {
            w.scalar("charts/episodic_return/leader", 7, -1.5).unwrap()
        });
        let mut at = 0;
        let mut records = 0;
        while at < bytes.len() {
            let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
            assert_eq!(
                u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap()),
                masked_crc(&bytes[at..at + 8])
            );
            let data = &bytes[at + 12..at + 12 + len];
            assert_eq!(
                u32::from_le_bytes(bytes[at + 12 + len..at + 16 + len].try_into().unwrap()),
                masked_crc(data)
            );
            at += 16 + len;
            records += 1;
            if records == 2 {
                assert!(
                    data.windows(29)
                        .any(|w| w == b"charts/episodic_return/leader")
                );
                assert!(data.windows(4).any(|w| w == (-1.5f32).to_le_bytes()));
            }
        }
        assert_eq!(records, 2);
        let parsed = super::records(&bytes);
        assert_eq!(parsed.iter().map(|r| r.0).collect::<Vec<_>>(), vec![0, 7]);
        assert_eq!(parsed.iter().map(|r| r.1.len()).sum::<usize>(), bytes.len());
        // A torn last record (a killed writer) is left out, the whole ones kept.
        assert_eq!(super::records(&bytes[..bytes.len() - 3]).len(), 1);
    }
}
