//! Reading a flight log back: every message in file order, and a summary of the file.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::error::LogError;

/// One message as read from a log.
#[derive(Debug, Clone, Copy)]
pub struct LogMessage<'a> {
    /// Channel topic (the service name for wire topics).
    pub topic: &'a str,
    /// Schema name.
    pub schema: &'a str,
    /// Receive time at the logger, `CLOCK_REALTIME` ns.
    pub log_time_ns: u64,
    /// The message's own stamp.
    pub publish_time_ns: u64,
    /// The publisher's sequence number (truncated to 32 bits).
    pub sequence: u32,
    /// The JSON message.
    pub data: &'a [u8],
}

/// One channel of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSummary {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema: String,
    /// Messages read.
    pub messages: u64,
}

/// What a log holds, as `mcap info` would show it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogSummary {
    /// The file.
    pub path: PathBuf,
    /// Channels in id order.
    pub channels: Vec<ChannelSummary>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages read.
    pub messages: u64,
    /// Earliest and latest log time, if any message was read.
    pub span_ns: Option<(u64, u64)>,
    /// Whether the file ends with its footer (false: the writer did not finish, e.g. it was
    /// killed; everything up to the last flush was still read).
    pub complete: bool,
    /// Why reading stopped early, for a damaged or truncated file.
    pub damage: Option<String>,
}

impl LogSummary {
    /// Messages read on `topic`.
    pub fn count(&self, topic: &str) -> u64 {
        self.channels
            .iter()
            .filter(|c| c.topic == topic)
            .map(|c| c.messages)
            .sum()
    }
}

/// Reads `path`, calling `on_message` for every message in file order, and summarises it. A
/// truncated file (a writer killed mid-run) is read up to its last complete chunk; the cut is
/// reported in [`LogSummary::damage`], not as an error.
pub fn read_log(
    path: &Path,
    on_message: impl FnMut(&LogMessage<'_>),
) -> Result<LogSummary, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_log_bytes(path, &bytes, on_message)
}

/// [`read_log`] on a log already in memory; `path` only names it in errors and the summary.
pub fn read_log_bytes(
    path: &Path,
    bytes: &[u8],
    mut on_message: impl FnMut(&LogMessage<'_>),
) -> Result<LogSummary, LogError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            reason: "it does not start with the mcap magic bytes".into(),
        });
    }
    if let Err(reason) = check_chunk_sizes(bytes) {
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            reason,
        });
    }
    let records = mcap::read::ChunkFlattener::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .map_err(|e| LogError::NotMcap {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;

    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelSummary> = BTreeMap::new();
    let mut summary = LogSummary {
        path: path.to_path_buf(),
        channels: Vec::new(),
        metadata: BTreeMap::new(),
        messages: 0,
        span_ns: None,
        complete: false,
        damage: None,
    };
    for record in records {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                summary.damage = Some(e.to_string());
                break;
            }
        };
        match record {
            mcap::records::Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            mcap::records::Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.entry(c.id).or_insert(ChannelSummary {
                    topic: c.topic,
                    schema,
                    messages: 0,
                });
            }
            mcap::records::Record::Message { header, data } => {
                let Some(channel) = channels.get_mut(&header.channel_id) else {
                    summary.damage =
                        Some(format!("message on unknown channel {}", header.channel_id));
                    break;
                };
                channel.messages += 1;
                summary.messages += 1;
                let t = header.log_time;
                summary.span_ns = Some(match summary.span_ns {
                    Some((a, b)) => (a.min(t), b.max(t)),
                    None => (t, t),
                });
                on_message(&LogMessage {
                    topic: &channel.topic,
                    schema: &channel.schema,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    sequence: header.sequence,
                    data: &data,
                });
            }
            mcap::records::Record::Metadata(m) => {
                summary.metadata.insert(m.name, m.metadata);
            }
            mcap::records::Record::Footer(_) => summary.complete = true,
            _ => {}
        }
    }
    summary.channels = channels.into_values().collect();
    Ok(summary)
}

impl fmt::Display for LogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "file:     {}", self.path.display())?;
        writeln!(f, "messages: {}", self.messages)?;
        match self.span_ns {
            Some((a, b)) => writeln!(
                f,
                "duration: {:.3} s (log time {a} .. {b} ns)",
                (b - a) as f64 / 1e9
            )?,
            None => writeln!(f, "duration: -")?,
        }
        writeln!(
            f,
            "complete: {}",
            if self.complete {
                "yes (summary and footer written)".to_owned()
            } else {
                format!(
                    "no, read up to the last flush ({})",
                    self.damage.as_deref().unwrap_or("no footer")
                )
            }
        )?;
        writeln!(f, "channels:")?;
        let width = self
            .channels
            .iter()
            .map(|c| c.topic.len())
            .max()
            .unwrap_or(0);
        for c in &self.channels {
            writeln!(
                f,
                "  {:<width$}  {:>8} msgs  {}",
                c.topic, c.messages, c.schema
            )?;
        }
        if !self.metadata.is_empty() {
            writeln!(f, "metadata:")?;
            for (name, entries) in &self.metadata {
                let keys: Vec<&str> = entries.keys().map(String::as_str).collect();
                writeln!(f, "  {name}: {}", keys.join(", "))?;
            }
        }
        Ok(())
    }
}

/// Largest decompressed chunk accepted, absolute and per compressed byte: a logger chunk is
/// under 1 MB, zstd rarely beats 100:1 on JSON.
const MAX_CHUNK_BYTES: u64 = 1 << 30;
const MAX_CHUNK_RATIO: u64 = 1024;

/// Walks the file's top-level records (opcode, u64 length, content) and refuses a chunk that
/// claims an implausible decompressed size, before the mcap reader would reserve it (a
/// corrupt size field would otherwise abort the process on allocation failure). Framing
/// damage is left for the mcap reader to report.
fn check_chunk_sizes(bytes: &[u8]) -> Result<(), String> {
    const CHUNK: u8 = 0x06;
    let u64_at = |b: &[u8], i: usize| -> Option<u64> {
        b.get(i..i + 8)
            .map(|s| u64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]]))
    };
    let mut i = mcap::MAGIC.len();
    while i + 9 <= bytes.len() {
        let opcode = bytes[i];
        let Some(len) = u64_at(bytes, i + 1) else {
            return Ok(());
        };
        let start = i + 9;
        let Some(end) = usize::try_from(len).ok().and_then(|l| start.checked_add(l)) else {
            return Ok(());
        };
        if end > bytes.len() {
            return Ok(());
        }
        if opcode == CHUNK {
            // start time, end time, uncompressed size, crc, compression (u32 len + text),
            // records (u64 len + bytes).
            let body = &bytes[start..end];
            if let Err(why) = check_chunk(body) {
                return Err(format!("the chunk at byte {i} {why}: the file is damaged"));
            }
        }
        i = end;
    }
    Ok(())
}

/// One chunk record's content: its declared decompressed size is plausible, and its zstd
/// data decompresses into exactly that much.
fn check_chunk(body: &[u8]) -> Result<(), String> {
    let u32_at = |i: usize| {
        body.get(i..i + 4)
            .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    };
    let u64_at = |i: usize| {
        body.get(i..i + 8)
            .map(|s| u64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]]))
    };
    let short = || "is cut short".to_owned();
    let size = u64_at(16).ok_or_else(short)?;
    let clen = u32_at(28).ok_or_else(short)? as usize;
    let compression = body.get(32..32 + clen).ok_or_else(short)?;
    let rlen = u64_at(32 + clen).ok_or_else(short)?;
    let records = usize::try_from(rlen)
        .ok()
        .and_then(|n| body.get(40 + clen..(40 + clen).checked_add(n)?))
        .ok_or_else(short)?;
    let limit = (records.len() as u64)
        .saturating_mul(MAX_CHUNK_RATIO)
        .clamp(1 << 20, MAX_CHUNK_BYTES);
    if size > limit {
        return Err(format!(
            "claims {size} decompressed bytes from {}",
            records.len()
        ));
    }
    let decompressed;
    let inner: &[u8] = match compression {
        b"zstd" => {
            decompressed = zstd::bulk::decompress(records, size as usize)
                .map_err(|e| format!("does not decompress into its declared {size} bytes ({e})"))?;
            &decompressed
        }
        b"" => records,
        other => {
            return Err(format!(
                "uses compression {:?}",
                String::from_utf8_lossy(other)
            ))
        }
    };
    if inner.len() as u64 != size {
        return Err(format!(
            "holds {} bytes, not the declared {size}",
            inner.len()
        ));
    }
    // The records inside must tile it exactly: the mcap reader would otherwise wait for (and
    // reserve) the bytes a corrupt length claims.
    let mut j = 0usize;
    while j < inner.len() {
        let len = inner
            .get(j + 1..j + 9)
            .map(|s| u64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]]));
        let end = len
            .and_then(|l| usize::try_from(l).ok())
            .and_then(|l| (j + 9).checked_add(l));
        match end {
            Some(e) if e <= inner.len() => j = e,
            _ => return Err(format!("holds a record at byte {j} that runs past its end")),
        }
    }
    Ok(())
}
