//! [`write_whatif`]: a what-if log — the recorded flight copied message for message, and the
//! replayed estimator's and planner's outputs on [`WHATIF_PREFIX`] channels — for `analyze`
//! to set side by side. Open loop: the replayed commands were never flown, so the
//! observations (and so the tracking error) stay the recorded flight's.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use flight_log::{
    ChannelId, LogWriter, RunMetadata, WHATIF_METADATA, WHATIF_PREFIX, WHATIF_TOPICS,
};
use runtime::config::MissionFile;
use runtime::replay::Tape;
use shared_types::topics::{visit_topics, Topic, TopicVisitor};
use shared_types::WireMessage;

/// One message of the recorded log.
struct Copied {
    topic: String,
    schema: String,
    log_time_ns: u64,
    publish_time_ns: u64,
    sequence: u32,
    data: Vec<u8>,
}

/// Adds the channels of the topics the new log holds: each recorded wire topic, and the
/// `whatif/` twin of each replayed one.
struct Channels<'a> {
    log: &'a mut LogWriter,
    recorded: &'a BTreeMap<String, ()>,
    whatif: &'a Tape,
    ids: BTreeMap<String, ChannelId>,
    error: Option<flight_log::LogError>,
}

impl TopicVisitor for Channels<'_> {
    fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
        let name = topic.info.name;
        if self.error.is_some() {
            return;
        }
        let mut add = |channel: String| match self.log.add_topic_as::<T>(&topic.info, &channel) {
            Ok(id) => {
                self.ids.insert(channel, id);
            }
            Err(e) => self.error = Some(e),
        };
        if self.recorded.contains_key(name) {
            add(name.to_owned());
        }
        if !self.whatif.messages(name).is_empty() {
            add(format!("{WHATIF_PREFIX}{name}"));
        }
    }
}

/// Writes `out`: the log `original` and, beside it, `whatif`'s messages (the replay with
/// `mission`). Returns the messages written.
pub fn write_whatif(
    original: &Path,
    out: &Path,
    mission: &MissionFile,
    whatif: &Tape,
) -> anyhow::Result<u64> {
    let mut copied = Vec::new();
    let summary = flight_log::read_log(original, |m| {
        copied.push(Copied {
            topic: m.topic.to_owned(),
            schema: m.schema.to_owned(),
            log_time_ns: m.log_time_ns,
            publish_time_ns: m.publish_time_ns,
            sequence: m.sequence,
            data: m.data.to_vec(),
        });
    })?;
    let mut log = LogWriter::create(out, 3)?;
    for (name, record) in &summary.metadata {
        log.write_metadata(name, record)?;
    }
    let mut meta = RunMetadata::new();
    meta.insert("of".into(), original.display().to_string());
    meta.insert("config_path".into(), mission.path().display().to_string());
    meta.insert("config".into(), mission.text().to_owned());
    meta.insert("open_loop".into(), "true".into());
    log.write_metadata(WHATIF_METADATA, &meta)?;

    let recorded: BTreeMap<String, ()> = copied.iter().map(|c| (c.topic.clone(), ())).collect();
    let mut channels = Channels {
        log: &mut log,
        recorded: &recorded,
        whatif,
        ids: BTreeMap::new(),
        error: None,
    };
    visit_topics(&mut channels);
    let (mut ids, error) = (channels.ids, channels.error);
    if let Some(e) = error {
        return Err(e.into());
    }
    for c in copied.iter().filter(|c| c.schema == "foxglove.Point2") {
        if !ids.contains_key(&c.topic) {
            ids.insert(c.topic.clone(), log.add_point2_channel(&c.topic)?);
        }
    }
    // A replayed message is logged when its recorded twin was (the same tick's).
    let mut log_times: BTreeMap<(&str, u64), u64> = BTreeMap::new();
    for c in copied
        .iter()
        .filter(|c| WHATIF_TOPICS.contains(&c.topic.as_str()))
    {
        if let Some(step) = step_of(&c.data) {
            log_times
                .entry((c.topic.as_str(), step))
                .or_insert(c.log_time_ns);
        }
    }
    for c in &copied {
        if let Some(&id) = ids.get(&c.topic) {
            log.write_json(id, &c.data, c.sequence, c.log_time_ns, c.publish_time_ns)?;
        }
    }
    for topic in WHATIF_TOPICS {
        let Some(&id) = ids.get(&format!("{WHATIF_PREFIX}{topic}")) else {
            continue;
        };
        for (seq, m) in whatif.messages(topic).iter().enumerate() {
            let at = log_times
                .get(&(topic, m.step))
                .copied()
                .unwrap_or(m.stamp_ns);
            log.write_json(id, m.json.as_bytes(), seq as u32, at, m.stamp_ns)?;
        }
    }
    log.finish()
        .with_context(|| format!("finishing {}", out.display()))
}

fn step_of(json: &[u8]) -> Option<u64> {
    let v: serde_json::Value = serde_json::from_slice(json).ok()?;
    v["header"]["step"].as_u64()
}
