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
    walk(path, bytes, |r| {
        if let Record::Message(m, _) = r {
            on_message(&m);
        }
    })
}

/// One record of a log as [`read_records`] walks it.
pub(crate) enum Record<'a> {
    /// A schema.
    Schema {
        id: u16,
        name: &'a str,
        data: &'a [u8],
    },
    /// A channel.
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
        metadata: &'a BTreeMap<String, String>,
    },
    /// A message, and its channel's id.
    Message(LogMessage<'a>, u16),
    /// A metadata record.
    Metadata {
        name: &'a str,
        entries: &'a BTreeMap<String, String>,
    },
}

/// Reads `path`, calling `on_record` for every schema, channel, message and metadata record
/// in file order (a log copied, [`crate::copy_with_metadata`]), and summarises it.
pub(crate) fn read_records(
    path: &Path,
    on_record: impl FnMut(Record<'_>),
) -> Result<LogSummary, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    walk(path, &bytes, on_record)
}

fn not_mcap(path: &Path, reason: impl Into<String>) -> LogError {
    LogError::NotMcap {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// The schemas and channels seen so far, and the summary being built.
struct Walker {
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, ChannelSummary>,
    summary: LogSummary,
}

impl Walker {
    /// Takes one record; an error is damage that ends the walk.
    fn visit(
        &mut self,
        record: mcap::records::Record<'_>,
        on_record: &mut impl FnMut(Record<'_>),
    ) -> Result<(), String> {
        match record {
            mcap::records::Record::Schema { header, data } => {
                on_record(Record::Schema {
                    id: header.id,
                    name: &header.name,
                    data: &data,
                });
                self.schemas.insert(header.id, header.name);
            }
            mcap::records::Record::Channel(c) => {
                if self.channels.contains_key(&c.id) {
                    return Ok(());
                }
                on_record(Record::Channel {
                    id: c.id,
                    schema_id: c.schema_id,
                    topic: &c.topic,
                    metadata: &c.metadata,
                });
                let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.insert(
                    c.id,
                    ChannelSummary {
                        topic: c.topic,
                        schema,
                        messages: 0,
                    },
                );
            }
            mcap::records::Record::Message { header, data } => {
                let Some(channel) = self.channels.get_mut(&header.channel_id) else {
                    return Err(format!("message on unknown channel {}", header.channel_id));
                };
                channel.messages += 1;
                let summary = &mut self.summary;
                summary.messages += 1;
                let t = header.log_time;
                summary.span_ns = Some(match summary.span_ns {
                    Some((a, b)) => (a.min(t), b.max(t)),
                    None => (t, t),
                });
                let message = LogMessage {
                    topic: &channel.topic,
                    schema: &channel.schema,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    sequence: header.sequence,
                    data: &data,
                };
                on_record(Record::Message(message, header.channel_id));
            }
            mcap::records::Record::Metadata(m) => {
                on_record(Record::Metadata {
                    name: &m.name,
                    entries: &m.metadata,
                });
                self.summary.metadata.insert(m.name, m.metadata);
            }
            mcap::records::Record::Footer(_) => self.summary.complete = true,
            _ => {}
        }
        Ok(())
    }
}

/// Walks the records of `bytes` (the whole, checked ones; a cut tail is the summary's
/// damage, not an error).
fn walk(
    path: &Path,
    bytes: &[u8],
    mut on_record: impl FnMut(Record<'_>),
) -> Result<LogSummary, LogError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(not_mcap(
            path,
            "it does not start with the mcap magic bytes",
        ));
    }
    // The mcap reader sees only the complete, checked records (it trusts lengths).
    let whole =
        crate::record_check::check_records(bytes).map_err(|reason| not_mcap(path, reason))?;
    let records = mcap::read::ChunkFlattener::new_with_options(
        &bytes[..whole],
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .map_err(|e| not_mcap(path, e.to_string()))?;

    let mut walker = Walker {
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        summary: LogSummary {
            path: path.to_path_buf(),
            channels: Vec::new(),
            metadata: BTreeMap::new(),
            messages: 0,
            span_ns: None,
            complete: false,
            damage: None,
        },
    };
    for record in records {
        match record {
            Ok(r) => {
                if let Err(damage) = walker.visit(r, &mut on_record) {
                    walker.summary.damage = Some(damage);
                    break;
                }
            }
            Err(e) => {
                walker.summary.damage = Some(e.to_string());
                break;
            }
        }
    }
    let Walker {
        channels,
        mut summary,
        ..
    } = walker;
    if whole < bytes.len() && summary.damage.is_none() && !summary.complete {
        summary.damage = Some(format!(
            "cut short: a record at byte {whole} runs past the end ({} bytes)",
            bytes.len()
        ));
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
        match self.metadata.get(crate::LOSS_METADATA) {
            Some(loss) => {
                let key = |k: &str| loss.get(k).map_or("0", String::as_str);
                let each: Vec<String> = loss
                    .iter()
                    .filter(|(k, v)| k.contains('/') && *v != "0")
                    .map(|(k, v)| format!("{k} {v}"))
                    .collect();
                let total = loss.get(crate::LOSS_TOTAL).map_or("?", String::as_str);
                let detail = if each.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", each.join(", "))
                };
                writeln!(
                    f,
                    "lost:     {total} messages sent but not in the log{detail}"
                )?;
                if key(crate::LOSS_NOT_LOGGED) != "0" {
                    writeln!(
                        f,
                        "          of them {} received but dropped: the log's writer was behind (the disk did not keep up)",
                        key(crate::LOSS_NOT_LOGGED)
                    )?;
                }
                if key(crate::LOSS_UNHEARD_PUBLISHERS) != "0" {
                    writeln!(
                        f,
                        "          of them {} from {} publishers never heard (they lived and ended while the logger could not read)",
                        key(crate::LOSS_UNHEARD_MESSAGES),
                        key(crate::LOSS_UNHEARD_PUBLISHERS)
                    )?;
                }
            }
            None => writeln!(f, "lost:     unknown (the logger did not finish the file)")?,
        }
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
                if name == crate::LOSS_METADATA {
                    continue; // shown above
                }
                let keys: Vec<&str> = entries.keys().map(String::as_str).collect();
                writeln!(f, "  {name}: {}", keys.join(", "))?;
            }
        }
        Ok(())
    }
}
