//! [`copy_with_metadata`]: a log copied record by record, with one metadata record added or
//! replaced (a flight labelled as a dataset after it was flown). Nothing is decoded: every
//! channel keeps its schema, and every message its bytes, times and sequence.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::LogError;
use crate::writer::{ChannelId, LogWriter, RunMetadata};

/// What a copy held.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CopySummary {
    /// Messages copied.
    pub messages: u64,
    /// Whether the source was whole (ended with its footer). A cut source is copied up to
    /// its last complete chunk, so the copy lacks what the source's damaged tail held.
    pub source_complete: bool,
}

/// Copies the log `src` to the new file `dst` (which must not exist), with the metadata
/// record `name` set to `entries` (written in place of the source's record of that name).
pub fn copy_with_metadata(
    src: &Path,
    dst: &Path,
    name: &str,
    entries: &RunMetadata,
    compression_level: u32,
) -> Result<CopySummary, LogError> {
    let mut out = LogWriter::create(dst, compression_level)?;
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelId> = BTreeMap::new();
    let mut metadata: Vec<(String, RunMetadata)> = Vec::new();
    let mut failed: Option<LogError> = None;
    // Schemas, channels and metadata come through the reader's records; messages through its
    // callback, in file order, after their channel.
    let summary = crate::reader::read_records(src, |record| {
        if failed.is_some() {
            return;
        }
        let done = match record {
            crate::reader::Record::Schema { id, name, data } => {
                schemas.insert(id, (name.to_owned(), String::from_utf8_lossy(data).into()));
                Ok(())
            }
            crate::reader::Record::Channel {
                id,
                schema_id,
                topic,
                metadata,
            } => {
                let (schema_name, schema) = schemas.get(&schema_id).cloned().unwrap_or_default();
                out.add_channel(&schema_name, &schema, topic, metadata)
                    .map(|c| {
                        channels.insert(id, c);
                    })
            }
            crate::reader::Record::Message(m, channel_id) => match channels.get(&channel_id) {
                Some(&c) => out.write_json(c, m.data, m.sequence, m.log_time_ns, m.publish_time_ns),
                None => Ok(()),
            },
            crate::reader::Record::Metadata {
                name: n,
                entries: e,
            } => {
                if n != name {
                    metadata.push((n.to_owned(), e.clone()));
                }
                Ok(())
            }
        };
        if let Err(e) = done {
            failed = Some(e);
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    for (n, e) in &metadata {
        out.write_metadata(n, e)?;
    }
    out.write_metadata(name, entries)?;
    let messages = out.finish()?;
    Ok(CopySummary {
        messages,
        source_complete: summary.complete && summary.damage.is_none(),
    })
}
