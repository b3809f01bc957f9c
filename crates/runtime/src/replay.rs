//! [`replay`]: runs a node over a recorded flight, tick by tick as lockstep runs it, and
//! [`compare`] finds the first tick whose output differs from the recording.
//!
//! The recording is a [`Tape`]: every message of every topic, as the log holds it (JSON),
//! in the order it was recorded. Each input gets, for tick k, exactly the messages its
//! [`Lockstep`](crate::Lockstep) rule makes due, which is what the bus delivered in a lockstep flight: so a
//! lockstep flight replays bit for bit. A real-time flight's ticks saw whatever had arrived
//! (and its budgets cut plans and inference short), so its replay is the lockstep answer to
//! the same observations, not a reproduction.

use std::collections::BTreeMap;

use crate::config::ClockMode;
use crate::node::{Node, PortsError, Tick, TickFailed};
use crate::node_ports::{Due, InputPort};

/// One recorded message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TapeMessage {
    /// Its `header.step`.
    pub step: u64,
    /// Its `header.stamp_ns`.
    pub stamp_ns: u64,
    /// The message, rendered as the log holds it.
    pub json: String,
}

/// A recorded flight: every topic's messages in recorded order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Tape {
    topics: BTreeMap<String, Vec<TapeMessage>>,
}

/// Replaying failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// A recorded message has no readable header.
    #[error("{topic}: message {index} has no header (step, stamp_ns): {reason}")]
    Header {
        /// Its topic.
        topic: String,
        /// Its index on the topic.
        index: usize,
        /// What was wrong.
        reason: String,
    },
    /// A recorded message is not a valid message of its topic's type.
    #[error("{topic}: the message of tick {step}: {reason}")]
    Message {
        /// Its topic.
        topic: &'static str,
        /// Its tick.
        step: u64,
        /// What was wrong.
        reason: String,
    },
    /// The node's port table cannot be run.
    #[error(transparent)]
    Ports(#[from] PortsError),
    /// The node's tick failed.
    #[error(transparent)]
    Tick(#[from] TickFailed),
}

impl Tape {
    /// An empty tape.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a message of `topic`, as JSON.
    pub fn push(&mut self, topic: &str, json: &str) -> Result<(), ReplayError> {
        let messages = self.topics.entry(topic.to_owned()).or_default();
        let header = |v: &serde_json::Value, key: &str| v["header"][key].as_u64();
        let v: serde_json::Value = serde_json::from_str(json).map_err(|e| ReplayError::Header {
            topic: topic.to_owned(),
            index: messages.len(),
            reason: e.to_string(),
        })?;
        let (Some(step), Some(stamp_ns)) = (header(&v, "step"), header(&v, "stamp_ns")) else {
            return Err(ReplayError::Header {
                topic: topic.to_owned(),
                index: messages.len(),
                reason: "header.step or header.stamp_ns is missing".into(),
            });
        };
        messages.push(TapeMessage {
            step,
            stamp_ns,
            json: json.to_owned(),
        });
        Ok(())
    }

    /// The messages of `topic` (none if it was not recorded).
    pub fn messages(&self, topic: &str) -> &[TapeMessage] {
        self.topics.get(topic).map_or(&[], Vec::as_slice)
    }

    /// Replaces the messages of `topic` (a replayed node's outputs standing in for the
    /// recorded ones).
    pub fn replace(&mut self, topic: &str, messages: Vec<TapeMessage>) {
        self.topics.insert(topic.to_owned(), messages);
    }

    /// The topics, in name order.
    pub fn topics(&self) -> impl Iterator<Item = &str> {
        self.topics.keys().map(String::as_str)
    }
}

/// Runs `node` over `tape`: a tick for every message of its lockstep trigger (older than a
/// tick already run: stale, skipped), on a clock of `period_ns`. Returns its outputs.
pub fn replay<N: Node>(node: &mut N, tape: &Tape, period_ns: u64) -> Result<Tape, ReplayError> {
    let ports = node.ports();
    let (trigger, _) = ports.check(N::NAME)?;
    // A source (a simulator) is what a recording stands for: there is nothing to replay it
    // from.
    let trigger = trigger.ok_or_else(|| PortsError {
        node: N::NAME,
        problem: "a source node (no lockstep trigger) is not replayed".into(),
    })?;
    let feeds: Vec<&[TapeMessage]> = ports
        .inputs
        .iter()
        .map(|p| tape.messages(p.info.name))
        .collect();
    let mut cursors = vec![0usize; feeds.len()];
    let mut seqs = vec![0u64; ports.outputs.len()];
    let (mut inputs, mut out) = (N::Inputs::default(), N::Outputs::default());
    let mut played = Tape::new();
    let mut next = 0;
    for m in feeds[trigger] {
        if m.step < next {
            continue;
        }
        let k = m.step;
        for ((port, feed), cursor) in ports.inputs.iter().zip(&feeds).zip(&mut cursors) {
            port.slot.clear(&mut inputs);
            deliver(port, feed, cursor, k, &mut inputs)?;
        }
        for port in &ports.outputs {
            port.slot.clear(&mut out);
        }
        let tick = Tick {
            k,
            now_ns: m.stamp_ns,
            clock: ClockMode::Lockstep,
            period_ns,
        };
        node.tick(&tick, &inputs, &mut out)
            .map_err(|source| TickFailed {
                node: N::NAME,
                k,
                source,
            })?;
        for (port, seq) in ports.outputs.iter().zip(&mut seqs) {
            while let Some((_, json)) = port.slot.take_json(&mut out, *seq) {
                *seq += 1;
                played.push(port.info.name, &json)?;
            }
        }
        next = k + 1;
    }
    Ok(played)
}

/// Puts the messages of `feed` due for tick `k` into `inputs`, from `cursor` on.
fn deliver<I>(
    port: &InputPort<I>,
    feed: &[TapeMessage],
    cursor: &mut usize,
    k: u64,
    inputs: &mut I,
) -> Result<(), ReplayError> {
    while let Some(m) = feed.get(*cursor) {
        match port.lockstep.due(m.step, k) {
            Due::Stale => {}
            Due::Now => port
                .slot
                .put_json(m.json.as_bytes(), inputs)
                .map_err(|reason| ReplayError::Message {
                    topic: port.info.name,
                    step: m.step,
                    reason,
                })?,
            Due::Later => break,
        }
        *cursor += 1;
    }
    Ok(())
}

/// Where a replayed topic first departs from its recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The tick.
    pub step: u64,
    /// The first field that differs (`vx`, `mean[1]`), or what is missing.
    pub field: String,
    /// Its recorded value (`-`: no message).
    pub recorded: String,
    /// Its replayed value (`-`: no message).
    pub replayed: String,
}

/// A replayed topic against its recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Ticks both hold.
    pub compared: usize,
    /// Ticks whose messages differ (or that one side lacks).
    pub differing: usize,
    /// The earliest of them.
    pub first: Option<Difference>,
}

/// Compares `replayed` with `recorded` tick by tick (the first message of each tick; the
/// publishers' sequence numbers aside, which only count what a publisher sent).
pub fn compare(recorded: &[TapeMessage], replayed: &[TapeMessage]) -> Comparison {
    let by_step = |ms: &[TapeMessage]| {
        let mut m: BTreeMap<u64, serde_json::Value> = BTreeMap::new();
        for msg in ms {
            let mut v = serde_json::from_str(&msg.json).unwrap_or(serde_json::Value::Null);
            if let Some(h) = v.get_mut("header").and_then(|h| h.as_object_mut()) {
                h.remove("seq");
            }
            m.entry(msg.step).or_insert(v);
        }
        m
    };
    let (a, b) = (by_step(recorded), by_step(replayed));
    let mut steps: Vec<u64> = a.keys().chain(b.keys()).copied().collect();
    steps.sort_unstable();
    steps.dedup();
    let mut out = Comparison {
        compared: 0,
        differing: 0,
        first: None,
    };
    let missing = || "-".to_owned();
    for step in steps {
        let diff = match (a.get(&step), b.get(&step)) {
            (Some(x), Some(y)) => {
                out.compared += 1;
                first_field_difference(x, y, String::new()).map(|(field, r, p)| Difference {
                    step,
                    field,
                    recorded: r,
                    replayed: p,
                })
            }
            (Some(x), None) => Some(Difference {
                step,
                field: "the whole message".into(),
                recorded: x.to_string(),
                replayed: missing(),
            }),
            (None, Some(y)) => Some(Difference {
                step,
                field: "the whole message".into(),
                recorded: missing(),
                replayed: y.to_string(),
            }),
            (None, None) => None,
        };
        if let Some(d) = diff {
            out.differing += 1;
            out.first.get_or_insert(d);
        }
    }
    out
}

/// The first leaf (in field order) where `a` and `b` differ: its path and both values.
fn first_field_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: String,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => x.iter().find_map(|(key, xv)| {
            let sub = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            match y.get(key) {
                Some(yv) => first_field_difference(xv, yv, sub),
                None => Some((sub, xv.to_string(), "-".into())),
            }
        }),
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (xv, yv))| first_field_difference(xv, yv, format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => Some((path, a.to_string(), b.to_string())),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn msg(step: u64, vx: f32) -> TapeMessage {
        TapeMessage {
            step,
            stamp_ns: step * 10,
            json: format!(
                r#"{{"header":{{"step":{step},"stamp_ns":{},"seq":{step}}},"vx":{vx},"m":[1,2]}}"#,
                step * 10
            ),
        }
    }

    use shared_types::topics::{PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
    use shared_types::{PayloadObservation, VelocityCommand, WireMessage};

    use crate::node::{Ports, Realtime, TickError};
    use crate::node_ports::{InputPort, Lockstep, OutputPort};

    /// Echoes, per tick, the observation's frame and the commands it saw.
    #[derive(Default)]
    struct Echo {
        seen: Vec<(u64, u64, Vec<u64>)>,
    }

    #[derive(Default)]
    struct In {
        obs: Option<PayloadObservation>,
        commands: Vec<VelocityCommand>,
    }

    #[derive(Default)]
    struct Out {
        command: Option<VelocityCommand>,
    }

    impl Node for Echo {
        type Inputs = In;
        type Outputs = Out;
        const NAME: &'static str = "echo";

        fn ports(&self) -> Ports<In, Out> {
            Ports {
                inputs: vec![
                    InputPort::latest(PAYLOAD_OBSERVATION, |i: &mut In| &mut i.obs)
                        .lockstep(Lockstep::Trigger),
                    InputPort::queue(VELOCITY_COMMAND, |i: &mut In| &mut i.commands)
                        .lockstep(Lockstep::UpTo { lag: 1 }),
                ],
                outputs: vec![OutputPort::new(VELOCITY_COMMAND, |o: &mut Out| {
                    &mut o.command
                })],
                realtime: Realtime::Period,
            }
        }

        fn tick(&mut self, tick: &Tick, i: &In, o: &mut Out) -> Result<(), TickError> {
            let frame = i.obs.map_or(u64::MAX, |o| o.frame_seq);
            let steps = i.commands.iter().map(|c| c.header.step).collect();
            self.seen.push((tick.k, frame, steps));
            let mut c = VelocityCommand::default();
            c.header.step = tick.k;
            c.header.stamp_ns = tick.now_ns;
            c.vx = frame as f32;
            o.command = Some(c);
            Ok(())
        }
    }

    fn obs(step: u64, frame: u64) -> String {
        let mut o = PayloadObservation {
            frame_seq: frame,
            ..Default::default()
        };
        o.header.step = step;
        o.header.stamp_ns = step * 250;
        o.to_json()
    }

    fn command(step: u64) -> String {
        let mut c = VelocityCommand::default();
        c.header.step = step;
        c.to_json()
    }

    #[test]
    fn replay_gives_each_tick_what_its_lockstep_rules_make_due_and_skips_stale_triggers() {
        let mut tape = Tape::new();
        for (step, frame) in [(0, 10), (1, 11), (1, 99), (3, 13)] {
            tape.push(PAYLOAD_OBSERVATION.info.name, &obs(step, frame))
                .unwrap();
        }
        for step in [0, 1, 2, 3] {
            tape.push(VELOCITY_COMMAND.info.name, &command(step))
                .unwrap();
        }
        let mut node = Echo::default();
        let out = replay(&mut node, &tape, 250).unwrap();
        // Tick 1 runs once, with the newer of its two observations (a `latest` input); tick
        // 3 (after a skipped tick 2) sees commands 1 and 2, the ones up to the tick before
        // it that it had not seen.
        assert_eq!(
            node.seen,
            vec![(0, 10, vec![]), (1, 99, vec![0]), (3, 13, vec![1, 2])]
        );
        let commands = out.messages(VELOCITY_COMMAND.info.name);
        let steps: Vec<(u64, u64)> = commands.iter().map(|m| (m.step, m.stamp_ns)).collect();
        assert_eq!(steps, vec![(0, 0), (1, 250), (3, 750)]);
        // Numbered as a publisher numbers them.
        assert!(
            commands[2].json.contains(r#""seq":2"#),
            "{}",
            commands[2].json
        );
    }

    #[test]
    fn a_tape_reads_each_messages_step_and_stamp_and_refuses_one_without_a_header() {
        let mut tape = Tape::new();
        tape.push("t", &msg(3, 0.5).json).unwrap();
        assert_eq!(tape.messages("t"), &[msg(3, 0.5)]);
        assert!(tape.messages("other").is_empty());
        let e = tape.push("t", r#"{"vx":1}"#).unwrap_err();
        assert!(e.to_string().contains("t: message 1 has no header"), "{e}");
    }

    #[test]
    fn compare_finds_the_first_differing_tick_and_field_and_ignores_sequence_numbers() {
        let recorded = [msg(0, 0.5), msg(1, 0.25), msg(2, 0.125)];
        let mut same = recorded.clone();
        same[1].json = same[1].json.replace(r#""seq":1"#, r#""seq":7"#);
        let c = compare(&recorded, &same);
        assert_eq!((c.compared, c.differing, c.first), (3, 0, None));

        let replayed = [msg(0, 0.5), msg(1, 0.375), msg(2, 0.0)];
        let c = compare(&recorded, &replayed);
        assert_eq!((c.compared, c.differing), (3, 2));
        let first = c.first.unwrap();
        assert_eq!(first.step, 1);
        assert_eq!(first.field, "vx");
        assert_eq!(
            (first.recorded.as_str(), first.replayed.as_str()),
            ("0.25", "0.375")
        );

        // A tick one side lacks is a difference too.
        let c = compare(&recorded, &recorded[..2]);
        assert_eq!(c.first.unwrap().step, 2);
    }
}
