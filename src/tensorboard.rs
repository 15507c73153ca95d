//! TensorBoard event files: a run's metrics rows as scalars that `tensorboard --logdir` plots
//! live, under Stable-Baselines3's tag names.
//!
//! The format is TensorFlow's record file: each record is its length (u64, little-endian), the
//! masked CRC-32C of those 8 bytes, the payload, and the payload's masked CRC-32C. The payload
//! is a protobuf `tensorflow.Event` (`wall_time` = 1, `step` = 2, `file_version` = 3,
//! `summary` = 5, `session_log` = 7), whose `Summary` holds `Value`s (`tag` = 1,
//! `simple_value` = 2). The protobuf wire format is written with the `protobuf` crate's
//! `CodedOutputStream`.

use crate::metrics::MetricsRow;
use anyhow::{Context, Result};
use protobuf::CodedOutputStream;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// How every event file's name starts (TensorBoard finds files by it).
pub const FILE_PREFIX: &str = "events.out.tfevents.";

/// The masked CRC-32C TensorFlow's record format stores: the checksum rotated right by 15
/// bits plus a constant.
pub fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One record of the file: length, its masked CRC, the payload, the payload's masked CRC.
pub fn record(payload: &[u8]) -> Vec<u8> {
    let len = (payload.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(payload.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&masked_crc(payload).to_le_bytes());
    out
}

/// What one event carries besides its time and step.
enum Body<'a> {
    /// The file's first event: the format version.
    FileVersion,
    /// Scalars: (tag, value) pairs.
    Scalars(&'a [(String, f32)]),
    /// A session (re)start: TensorBoard then drops the events of earlier sessions at this step
    /// and later (a resumed run's killed tail).
    SessionStart,
}

/// The protobuf bytes of one `Event`.
fn event(wall_time: f64, step: i64, body: Body) -> protobuf::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut os = CodedOutputStream::vec(&mut out);
        os.write_double(1, wall_time)?;
        os.write_int64(2, step)?;
        match body {
            Body::FileVersion => os.write_string(3, "brain.Event:2")?,
            Body::Scalars(values) => {
                let mut summary = Vec::new();
                {
                    let mut ss = CodedOutputStream::vec(&mut summary);
                    for (tag, v) in values {
                        let mut value = Vec::new();
                        {
                            let mut vs = CodedOutputStream::vec(&mut value);
                            vs.write_string(1, tag)?;
                            vs.write_float(2, *v)?;
                            vs.flush()?;
                        }
                        ss.write_bytes(1, &value)?;
                    }
                    ss.flush()?;
                }
                os.write_bytes(5, &summary)?;
            }
            Body::SessionStart => {
                // SessionLog { status = START (1) }
                let mut log = Vec::new();
                {
                    let mut ls = CodedOutputStream::vec(&mut log);
                    ls.write_enum(1, 1)?;
                    ls.flush()?;
                }
                os.write_bytes(7, &log)?;
            }
        }
        os.flush()?;
    }
    Ok(out)
}

/// Seconds since the Unix epoch (an event's `wall_time`).
fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// An open event file in a run directory.
pub struct EventWriter {
    path: PathBuf,
    file: BufWriter<File>,
}

impl EventWriter {
    /// Starts a new event file in `dir` (`events.out.tfevents.<seconds>.<host>.<pid>`, the name
    /// TensorFlow's writers use) with its version record. `resumed_from` is the env step a
    /// resumed run continues from: a session-start event then tells TensorBoard to drop the
    /// earlier session's events after it.
    pub fn create(dir: &Path, resumed_from: Option<u64>) -> Result<EventWriter> {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty() && !h.contains(['/', '\\']))
            .unwrap_or_else(|| "localhost".to_string());
        let path = dir.join(format!(
            "{FILE_PREFIX}{}.{host}.{}",
            now() as u64,
            std::process::id()
        ));
        let file = File::create(&path)
            .with_context(|| format!("{}: cannot create the event file", path.display()))?;
        let mut writer = EventWriter {
            path,
            file: BufWriter::new(file),
        };
        writer.put(0, Body::FileVersion)?;
        if let Some(step) = resumed_from {
            writer.put(step as i64 + 1, Body::SessionStart)?;
        }
        writer.flush()?;
        Ok(writer)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one event.
    fn put(&mut self, step: i64, body: Body) -> Result<()> {
        let payload = event(now(), step, body)
            .with_context(|| format!("{}: cannot encode an event", self.path.display()))?;
        self.file
            .write_all(&record(&payload))
            .with_context(|| format!("{}: cannot write", self.path.display()))
    }

    /// Appends scalars at `step`.
    pub fn scalars(&mut self, step: u64, values: &[(String, f32)]) -> Result<()> {
        self.put(step as i64, Body::Scalars(values))
    }

    /// Appends a metrics row's scalars ([`row_scalars`]) at its env step and flushes, so that
    /// TensorBoard sees each update as it happens.
    pub fn row(&mut self, row: &MetricsRow) -> Result<()> {
        self.scalars(row.env_steps, &row_scalars(row))?;
        self.flush()
    }

    /// Writes what is buffered to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.file
            .flush()
            .with_context(|| format!("{}: cannot write", self.path.display()))
    }
}

/// A metrics row as TensorBoard scalars. Stable-Baselines3's tags where it has one:
/// `rollout/ep_rew_mean`, `rollout/ep_len_mean`, `rollout/success_rate`, `train/policy_loss`,
/// `train/value_loss`, `train/entropy_loss` (minus the entropy, as SB3 logs it),
/// `train/approx_kl`, `train/clip_fraction`, `train/explained_variance`,
/// `train/learning_rate`, `time/fps`, and on evaluated updates `eval/success_rate` and
/// `eval/mean_reward`; then ours: `rollout/targets_mean`, `train/grad_norm`, SAC and TD3's
/// `train/actor_loss`, `train/critic_loss`, `train/q_value`, `train/buffer_size`, SAC's
/// `train/ent_coef`, `time/wall_s`, and each reward term's mean per episode as `reward/<name>`.
/// Every value is the row's, as `metrics.csv` holds it (before rounding).
pub fn row_scalars(row: &MetricsRow) -> Vec<(String, f32)> {
    let s = &row.stats;
    let mut out: Vec<(String, f32)> = [
        ("rollout/ep_rew_mean", row.mean_return),
        ("rollout/ep_len_mean", row.mean_length),
        ("rollout/success_rate", row.success_rate),
        ("rollout/targets_mean", row.mean_targets),
        ("train/policy_loss", s.policy_loss),
        ("train/value_loss", s.value_loss),
        ("train/entropy_loss", -s.entropy),
        ("train/approx_kl", s.approx_kl),
        ("train/clip_fraction", s.clip_fraction),
        ("train/explained_variance", s.explained_variance),
        ("train/learning_rate", s.learning_rate),
        ("train/grad_norm", s.grad_norm),
        ("time/fps", row.steps_per_second),
        ("time/wall_s", row.wall_s),
    ]
    .into_iter()
    .map(|(t, v)| (t.to_string(), v))
    .collect();
    let mut add = |tag: &str, v: Option<f32>| {
        if let Some(v) = v {
            out.push((tag.to_string(), v));
        }
    };
    if s.q_value.is_some() {
        add("train/actor_loss", Some(s.policy_loss));
        add("train/critic_loss", Some(s.value_loss));
    }
    add("train/q_value", s.q_value);
    add("train/ent_coef", s.temperature);
    add("train/buffer_size", s.buffer_size.map(|n| n as f32));
    add("eval/success_rate", row.eval_success_rate);
    add("eval/mean_reward", row.eval_mean_return);
    if let Some(means) = row.terms.means {
        for (name, m) in row.terms.names.iter().zip(means) {
            out.push((format!("reward/{name}"), m));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_and_its_mask_match_the_reference_values() {
        // The CRC-32C check value of RFC 3720 (iSCSI), and TensorFlow's mask applied to it.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        // ((crc >> 15) | (crc << 17)) + 0xa282ead8, worked out by hand.
        assert_eq!(masked_crc(b"123456789"), 0xc78a_b0e5);
    }

    #[test]
    fn a_record_frames_its_payload_with_both_checksums() {
        let rec = record(b"abc");
        assert_eq!(rec.len(), 8 + 4 + 3 + 4);
        assert_eq!(&rec[..8], &3u64.to_le_bytes());
        assert_eq!(&rec[8..12], &masked_crc(&3u64.to_le_bytes()).to_le_bytes());
        assert_eq!(&rec[12..15], b"abc");
        assert_eq!(&rec[15..], &masked_crc(b"abc").to_le_bytes());
    }

    #[test]
    fn a_scalar_event_is_the_protobuf_tensorboard_reads() {
        let values = [("train/value_loss".to_string(), 0.5f32)];
        let bytes = event(2.0, 300, Body::Scalars(&values)).unwrap();
        let mut expected = vec![0x09];
        expected.extend_from_slice(&2.0f64.to_le_bytes());
        expected.extend_from_slice(&[0x10, 0xac, 0x02]); // step 300 as a varint
        let value: Vec<u8> = [&[0x0a, 16][..], b"train/value_loss", &[0x15]]
            .concat()
            .into_iter()
            .chain(0.5f32.to_le_bytes())
            .collect();
        let summary: Vec<u8> = [&[0x0a, value.len() as u8][..], &value].concat();
        expected.extend_from_slice(&[0x2a, summary.len() as u8]);
        expected.extend_from_slice(&summary);
        assert_eq!(bytes, expected);
    }
}
