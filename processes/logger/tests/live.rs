//! The live view (feature `live`): a WebSocket client speaking Foxglove's protocol connects
//! to the real logger, subscribes to every channel it advertises, and receives a message of
//! each while the bus carries every topic and camera frames.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::net::TcpStream;
use std::process::Command;
use std::time::{Duration, Instant};

use harness::{write_mission, ChildGuard, TempDir};
use runtime::{Bus, BusConfig, FramePublisher};
use shared_types::topics::{visit_topics, LOG_LINE, PAYLOAD_OBSERVATION, WAYPOINTS};
use shared_types::{
    FrameHeader, LogLine, PayloadObservation, PixelFormat, Text256, Topic, TopicVisitor,
    TrackState, Waypoints, WireMessage,
};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

const LOGGER: &str = env!("CARGO_BIN_EXE_logger");

/// One publisher per topic, sending its type's default message.
struct Everything(Vec<Box<dyn FnMut()>>);

impl Everything {
    fn open(bus: &Bus) -> Self {
        struct Open<'a>(&'a Bus, Vec<Box<dyn FnMut()>>);
        impl TopicVisitor for Open<'_> {
            fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
                let mut p = self.0.publisher(topic).unwrap();
                self.1.push(Box::new(move || {
                    p.send(T::default()).unwrap();
                }));
            }
        }
        let mut open = Open(bus, Vec::new());
        visit_topics(&mut open);
        Self(open.1)
    }
}

/// The address the logger says it serves on.
fn live_address(lines: &mut impl Iterator<Item = std::io::Result<String>>) -> String {
    for line in lines {
        let line = line.unwrap();
        if let Some(a) = line.strip_prefix("live view: ws://") {
            return a.split_whitespace().next().unwrap().to_owned();
        }
    }
    panic!("the logger never said where it serves");
}

fn connect(address: &str) -> tungstenite::WebSocket<TcpStream> {
    let stream = TcpStream::connect(address).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut request = format!("ws://{address}").into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    tungstenite::client(request, stream).unwrap().0
}

/// Reads the next message, `None` after the read timeout.
fn read(ws: &mut tungstenite::WebSocket<TcpStream>) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// A camera: frames, their tracked observations, waypoints to follow, and log lines.
struct Camera {
    frames: FramePublisher,
    obs: runtime::Publisher<PayloadObservation>,
    goals: runtime::Publisher<Waypoints>,
    lines: runtime::Publisher<LogLine>,
}

impl Camera {
    fn open(bus: &Bus) -> Self {
        Self {
            frames: FramePublisher::create(bus).unwrap(),
            obs: bus.publisher(PAYLOAD_OBSERVATION).unwrap(),
            goals: bus.publisher(WAYPOINTS).unwrap(),
            lines: bus.publisher(LOG_LINE).unwrap(),
        }
    }

    fn send(&mut self, round: u64) {
        let stamp = runtime::monotonic_ns();
        let mut h = FrameHeader {
            frame_seq: round,
            width_px: 64,
            height_px: 48,
            format: PixelFormat::Rgb8.to_wire(),
            ..Default::default()
        };
        h.header.stamp_ns = stamp;
        self.frames.send(h, &[128; 64 * 48 * 3]).unwrap();
        let mut o = PayloadObservation {
            frame_seq: round,
            frame_stamp_ns: stamp,
            u_px: 20.0,
            v_px: 20.0,
            area_px: 30.0,
            track_state: TrackState::Stable.to_wire(),
            ..Default::default()
        };
        o.header.stamp_ns = stamp;
        o.header.step = round;
        self.obs.send(o).unwrap();
        let mut w = Waypoints {
            count: 1,
            started: 1,
            ..Default::default()
        };
        w.u_px[0] = 23.0;
        w.v_px[0] = 24.0;
        // Scored once the next round's observation comes.
        w.header.step = round;
        self.goals.send(w).unwrap();
        self.lines
            .send(LogLine {
                level: 2,
                message: Text256::new("hello from the test"),
                ..Default::default()
            })
            .unwrap();
    }
}

#[test]
fn a_foxglove_client_receives_a_message_of_every_channel_live() {
    let tmp = TempDir::new("logger_live").unwrap();
    let domain = harness::DomainGuard::new("logger_live");
    let prefix = domain.prefix().to_owned();
    let mission = write_mission(
        tmp.path(),
        &prefix,
        "[logger]\ndir = \"logs\"\nflush_period_s = 0.5\nlive = \"127.0.0.1:0\"\n",
    )
    .unwrap();
    let mut cmd = Command::new(LOGGER);
    cmd.arg("--config")
        .arg(&mission)
        .arg("--output")
        .arg(tmp.path().join("run.mcap"));
    let mut logger = ChildGuard::spawn("logger", &mut cmd).unwrap();
    let mut stdout = logger.stdout_lines().unwrap();
    let address = live_address(&mut stdout);
    let mut ws = connect(&address);

    // The channels it advertises: the log's, every topic and the Foxglove ones.
    let mut channels: BTreeMap<u64, String> = BTreeMap::new();
    let start = Instant::now();
    while channels.len() < shared_types::topics::ALL_TOPICS.len() + 5 {
        assert!(start.elapsed() < Duration::from_secs(20), "{channels:?}");
        let Some(Message::Text(text)) = read(&mut ws) else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if v["op"] == "advertise" {
            for c in v["channels"].as_array().unwrap() {
                assert_eq!(c["encoding"], "json");
                assert!(c["schema"].as_str().unwrap().starts_with('{'));
                channels.insert(
                    c["id"].as_u64().unwrap(),
                    c["topic"].as_str().unwrap().into(),
                );
            }
        }
    }
    let subscriptions: Vec<serde_json::Value> = channels
        .keys()
        .map(|&id| serde_json::json!({"id": id, "channelId": id}))
        .collect();
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(subscribe.to_string().into()))
        .unwrap();

    // Rounds of everything until every channel has been heard.
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_live").unwrap();
    let mut everything = Everything::open(&bus);
    let mut camera = Camera::open(&bus);
    let mut heard: BTreeSet<String> = BTreeSet::new();
    let start = Instant::now();
    let mut round = 0;
    while heard.len() < channels.len() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "never heard {:?}",
            channels
                .values()
                .filter(|t| !heard.contains(*t))
                .collect::<Vec<_>>()
        );
        for send in &mut everything.0 {
            send();
        }
        camera.send(round);
        round += 1;
        let until = Instant::now() + Duration::from_millis(250);
        while Instant::now() < until {
            if let Some(Message::Binary(data)) = read(&mut ws) {
                // Opcode 1 (message data), subscription id, log time, the JSON message.
                assert_eq!(data[0], 1);
                let id = u32::from_le_bytes(data[1..5].try_into().unwrap());
                let json: serde_json::Value = serde_json::from_slice(&data[13..]).unwrap();
                let topic = &channels[&u64::from(id)];
                if topic == flight_log::foxglove::IMAGE_CHANNEL.topic {
                    assert_eq!(json["format"], "jpeg");
                }
                heard.insert(topic.clone());
            }
        }
    }
    drop((everything, camera, bus));
    logger.signal(libc::SIGINT);
    assert!(logger
        .wait_timeout(Duration::from_secs(10))
        .unwrap()
        .success());
    assert!(stdout.any(|l| l.unwrap().starts_with("log: ")));
}
