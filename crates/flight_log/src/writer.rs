//! [`LogWriter`]: one mcap file per run, one JSON channel per topic.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::BufWriter;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use shared_types::{TopicInfo, WireMessage};

use crate::error::LogError;
use crate::schema_name;

/// Key-value pairs of a metadata record.
pub type RunMetadata = BTreeMap<String, String>;

/// A channel of an open log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(u16);

/// A channel as it was added: what a live view serves it as.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The channel.
    pub id: ChannelId,
    /// Its topic.
    pub topic: String,
    /// Its schema's name.
    pub schema_name: String,
    /// Its JSON Schema.
    pub schema: String,
}

/// Writes a flight log. Messages are rendered to JSON into a reused buffer, so a write does
/// not allocate once the buffer has grown to the largest message.
pub struct LogWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    json: String,
    messages: u64,
    channels: Vec<ChannelInfo>,
}

impl std::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish()
    }
}

impl LogWriter {
    /// Creates `path` (owner-only permissions; the directory must exist) with zstd chunks at
    /// `compression_level`.
    pub fn create(path: &Path, compression_level: u32) -> Result<Self, LogError> {
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(|source| LogError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(compression_level)
            .profile("")
            .library(concat!("latent-flight ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|source| LogError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            json: String::with_capacity(4096),
            messages: 0,
            channels: Vec::new(),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file was renamed to `path` (errors name it there).
    pub fn renamed(&mut self, path: &Path) {
        path.clone_into(&mut self.path);
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn mcap_err(&self, source: mcap::McapError) -> LogError {
        LogError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Adds the channel of `topic`, whose messages are `T`, with `T`'s JSON Schema.
    pub fn add_topic<T: WireMessage>(&mut self, topic: &TopicInfo) -> Result<ChannelId, LogError> {
        self.add_topic_as::<T>(topic, topic.name)
    }

    /// Adds a channel named `channel` whose messages are `T` (a topic's messages under
    /// another name: a what-if log's replayed topics).
    pub fn add_topic_as<T: WireMessage>(
        &mut self,
        topic: &TopicInfo,
        channel: &str,
    ) -> Result<ChannelId, LogError> {
        let schema = T::json_schema();
        let mut meta = BTreeMap::new();
        meta.insert("type_name".to_owned(), T::TYPE_NAME.to_owned());
        meta.insert("rate_hz".to_owned(), topic.rate_hz.to_string());
        self.add_channel(&schema_name(T::TYPE_NAME), &schema, channel, &meta)
    }

    /// Adds a `foxglove.Point2` channel named `topic`.
    pub fn add_point2_channel(&mut self, topic: &str) -> Result<ChannelId, LogError> {
        self.add_channel(
            "foxglove.Point2",
            crate::foxglove::POINT2_SCHEMA,
            topic,
            &BTreeMap::new(),
        )
    }

    /// Adds one of the Foxglove channels ([`crate::foxglove`]).
    pub fn add_foxglove_channel(
        &mut self,
        channel: &crate::foxglove::FoxgloveChannel,
    ) -> Result<ChannelId, LogError> {
        self.add_channel(
            channel.schema_name,
            channel.schema,
            channel.topic,
            &BTreeMap::new(),
        )
    }

    /// Adds a `json` channel on `topic` with the JSON Schema `schema` named `schema_name`.
    pub(crate) fn add_channel(
        &mut self,
        schema_name: &str,
        schema: &str,
        topic: &str,
        meta: &BTreeMap<String, String>,
    ) -> Result<ChannelId, LogError> {
        let schema_id = self
            .writer
            .add_schema(schema_name, "jsonschema", schema.as_bytes())
            .map_err(|e| self.mcap_err(e))?;
        let id = self
            .writer
            .add_channel(schema_id, topic, "json", meta)
            .map_err(|e| self.mcap_err(e))?;
        self.channels.push(ChannelInfo {
            id: ChannelId(id),
            topic: topic.to_owned(),
            schema_name: schema_name.to_owned(),
            schema: schema.to_owned(),
        });
        Ok(ChannelId(id))
    }

    /// Every channel added so far, in order.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// Writes a metadata record.
    pub fn write_metadata(&mut self, name: &str, entries: &RunMetadata) -> Result<(), LogError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_owned(),
                metadata: entries.clone(),
            })
            .map_err(|e| self.mcap_err(e))
    }

    /// Writes `msg` on `channel`: publish time = `header.stamp_ns`, sequence = `header.seq`.
    pub fn write<T: WireMessage>(
        &mut self,
        channel: ChannelId,
        msg: &T,
        log_time_ns: u64,
    ) -> Result<(), LogError> {
        self.json.clear();
        msg.write_json(&mut self.json);
        let header = msg.header();
        self.write_raw(channel, header.seq as u32, log_time_ns, header.stamp_ns)
    }

    /// Writes a message already rendered as `json` (copied from another log).
    pub fn write_json(
        &mut self,
        channel: ChannelId,
        json: &[u8],
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<(), LogError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel.0,
            sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.write_bytes(&header, json)
    }

    /// Writes a `foxglove.Point2` message.
    pub fn write_point2(
        &mut self,
        channel: ChannelId,
        x: f32,
        y: f32,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<(), LogError> {
        self.json.clear();
        crate::foxglove::point2_json(x, y, &mut self.json);
        self.write_raw(channel, sequence, log_time_ns, publish_time_ns)
    }

    fn write_raw(
        &mut self,
        channel: ChannelId,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), LogError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel.0,
            sequence,
            log_time,
            publish_time,
        };
        let json = std::mem::take(&mut self.json);
        let written = self.write_bytes(&header, json.as_bytes());
        self.json = json;
        written
    }

    fn write_bytes(
        &mut self,
        header: &mcap::records::MessageHeader,
        json: &[u8],
    ) -> Result<(), LogError> {
        self.writer
            .write_to_known_channel(header, json)
            .map_err(|source| LogError::Mcap {
                path: self.path.clone(),
                source,
            })?;
        self.messages += 1;
        Ok(())
    }

    /// Closes the current chunk and flushes it to the file: everything written so far
    /// survives a crash of the process.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.writer.flush().map_err(|e| self.mcap_err(e))
    }

    /// Writes the summary and index and closes the file; returns the messages written.
    pub fn finish(mut self) -> Result<u64, LogError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        Ok(self.messages)
    }
}
