//! `[tunnel]`: where this host meets the other, and what crosses.

use std::path::PathBuf;

use serde::Deserialize;
use serde_inline_default::serde_inline_default;
use shared_types::topics::{self, topic_by_short_name, CLOCK_OFFSET, CLOCK_PROBE, CLOCK_REPLY};
use shared_types::TopicInfo;

/// The `[tunnel]` section.
#[serde_inline_default]
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TunnelConfig {
    /// Zenoh endpoints this host listens on for the other side (`tcp/<address>:<port>`):
    /// the drone side's.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Zenoh endpoints of the other side this host connects to: the base station's, the one
    /// address to change when the drone side moves. Tried again until it answers.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Topics this host sends to the other side (names of the topic table, without
    /// `latent_flight/`).
    pub send: Vec<String>,
    /// Topics this host takes from the other side.
    pub receive: Vec<String>,
    /// How often the tunnel asks whether anything changed: the other side's offers (also
    /// asked at every wake), the crossing topics not seen on this host yet. Cheap; a change
    /// brings a look for services appearing and going (see `tunnel::discovery`).
    #[serde_inline_default(0.1)]
    pub check_period_s: f64,
    /// After a change, one more look this much later (a service's first port can come a
    /// moment after the service).
    #[serde_inline_default(1.0)]
    pub recheck_s: f64,
    /// A look regardless, this often, in case a change went unseen (a look holds up the
    /// samples behind it).
    #[serde_inline_default(30.0)]
    pub full_discovery_period_s: f64,
    /// How often a following host probes the leader's clock.
    #[serde_inline_default(0.5)]
    pub probe_period_s: f64,
    /// Silence of the other side (no clock exchange) after which it counts as gone.
    #[serde_inline_default(1.5)]
    pub peer_silent_s: f64,
    /// A Zenoh config file (json5) for what this section does not set (TLS certificates,
    /// user/password authentication), relative to the mission file. Its endpoints and
    /// scouting are replaced by this section's.
    #[serde(default)]
    pub zenoh_config: Option<PathBuf>,
}

/// What crosses, in both directions, as service names.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    /// Topics sent to the other side.
    pub send: Vec<&'static TopicInfo>,
    /// Topics taken from the other side.
    pub receive: Vec<&'static TopicInfo>,
}

impl Crossing {
    /// Whether the service `name` may cross (either way).
    pub fn admits(&self, name: &str) -> bool {
        self.send
            .iter()
            .chain(&self.receive)
            .any(|t| t.name == name)
    }
}

/// The clock handshake's topics, which the tunnel adds itself: a following host sends probes
/// and takes replies, the leader the reverse.
fn clock_topics(follows: bool) -> (&'static TopicInfo, &'static TopicInfo) {
    if follows {
        (&CLOCK_PROBE.info, &CLOCK_REPLY.info)
    } else {
        (&CLOCK_REPLY.info, &CLOCK_PROBE.info)
    }
}

impl TunnelConfig {
    /// The topics that cross, or the key that is wrong and why; `follows`: whether this host
    /// follows the other's clock.
    pub fn crossing(&self, follows: bool) -> Result<Crossing, (String, String)> {
        let send = resolve("send", &self.send)?;
        let receive = resolve("receive", &self.receive)?;
        if let Some(t) = send.iter().find(|t| receive.contains(t)) {
            let why = format!("{} is in send too: a topic crosses one way", t.short_name());
            return Err(("receive".into(), why));
        }
        let (out, back) = clock_topics(follows);
        Ok(Crossing {
            send: send.into_iter().chain([out]).collect(),
            receive: receive.into_iter().chain([back]).collect(),
        })
    }

    /// The first key that is wrong, and why.
    pub fn check(&self) -> Result<(), (String, String)> {
        if self.listen.is_empty() && self.connect.is_empty() {
            let why = "neither listen nor connect is set: name where this host meets the other";
            return Err(("listen".into(), why.into()));
        }
        for (key, endpoints) in [("listen", &self.listen), ("connect", &self.connect)] {
            if let Some(e) = endpoints.iter().find(|e| !is_endpoint(e)) {
                let why = format!("{e:?} is not a Zenoh endpoint like \"tcp/192.168.10.2:7447\"");
                return Err((key.into(), why));
            }
        }
        for (key, v) in [
            ("check_period_s", self.check_period_s),
            ("recheck_s", self.recheck_s),
            ("full_discovery_period_s", self.full_discovery_period_s),
            ("probe_period_s", self.probe_period_s),
            ("peer_silent_s", self.peer_silent_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err((key.into(), "must be a positive number of seconds".into()));
            }
        }
        Ok(())
    }
}

/// Whether `t` is one of the clock handshake's topics (the tunnel's own).
pub fn is_clock_topic(t: &TopicInfo) -> bool {
    [&CLOCK_PROBE.info, &CLOCK_REPLY.info, &CLOCK_OFFSET.info].contains(&t)
}

/// Whether `e` reads as `<protocol>/<address>` with a port.
fn is_endpoint(e: &str) -> bool {
    e.split_once('/').is_some_and(|(proto, addr)| {
        ["tcp", "udp", "tls", "quic"].contains(&proto) && addr.rsplit_once(':').is_some()
    })
}

fn resolve(key: &str, names: &[String]) -> Result<Vec<&'static TopicInfo>, (String, String)> {
    let mut out: Vec<&'static TopicInfo> = Vec::with_capacity(names.len());
    for n in names {
        let Some(t) = topic_by_short_name(n) else {
            let known: Vec<_> = topics::ALL_TOPICS.iter().map(|t| t.short_name()).collect();
            let why = format!("{n:?} is no topic; the topics are {}", known.join(", "));
            return Err((key.into(), why));
        };
        if is_clock_topic(t) {
            let why = format!("{n:?} is the tunnel's own: it carries the clock itself");
            return Err((key.into(), why));
        }
        if !out.contains(&t) {
            out.push(t);
        }
    }
    Ok(out)
}

/// A drone side's section listening on loopback, nothing named to cross (tests).
#[cfg(test)]
pub(crate) fn example() -> TunnelConfig {
    TunnelConfig {
        listen: vec!["tcp/127.0.0.1:7447".into()],
        connect: vec![],
        send: vec![],
        receive: vec![],
        check_period_s: 0.1,
        recheck_s: 1.0,
        full_discovery_period_s: 30.0,
        probe_period_s: 0.5,
        peer_silent_s: 1.5,
        zenoh_config: None,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn cfg(send: &[&str], receive: &[&str]) -> TunnelConfig {
        TunnelConfig {
            send: send.iter().map(|s| s.to_string()).collect(),
            receive: receive.iter().map(|s| s.to_string()).collect(),
            ..example()
        }
    }

    #[test]
    fn the_named_topics_and_the_clock_cross_and_nothing_else() {
        let c = cfg(
            &["payload_observation", "drone_telemetry"],
            &["velocity_command"],
        );
        assert_eq!(c.check(), Ok(()));
        let x = c.crossing(false).unwrap();
        assert!(x.admits("latent_flight/payload_observation"));
        assert!(x.admits("latent_flight/velocity_command"));
        // The leader sends replies and takes probes.
        assert!(x.send.contains(&&CLOCK_REPLY.info) && x.receive.contains(&&CLOCK_PROBE.info));
        assert!(!x.admits("latent_flight/health"));
        assert!(!x.admits("latent_flight/log"));
        assert!(!x.admits("latent_flight/clock_offset"));
        let f = c.crossing(true).unwrap();
        assert!(f.send.contains(&&CLOCK_PROBE.info) && f.receive.contains(&&CLOCK_REPLY.info));
    }

    #[test]
    fn a_wrong_topic_or_endpoint_is_named() {
        let (key, why) = cfg(&["observation"], &[]).crossing(false).unwrap_err();
        assert_eq!(key, "send");
        assert!(why.contains("\"observation\" is no topic") && why.contains("payload_observation"));
        let (key, why) = cfg(&["health"], &["health"]).crossing(false).unwrap_err();
        assert_eq!((key.as_str(), why.contains("one way")), ("receive", true));
        let (_, why) = cfg(&["clock_offset"], &[]).crossing(false).unwrap_err();
        assert!(why.contains("tunnel's own"), "{why}");

        let mut c = cfg(&[], &[]);
        c.listen = vec!["127.0.0.1:7447".into()];
        assert_eq!(c.check().unwrap_err().0, "listen");
        c.listen.clear();
        assert!(c
            .check()
            .unwrap_err()
            .1
            .contains("neither listen nor connect"));
        c.connect = vec!["tcp/10.0.0.1:7447".into()];
        assert_eq!(c.check(), Ok(()));
        c.probe_period_s = 0.0;
        assert_eq!(c.check().unwrap_err().0, "probe_period_s");
    }
}
