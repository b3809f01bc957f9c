//! The real logger writes Foxglove's channels: camera frames as JPEG images at the image
//! rate, one set of annotations per image with its timestamp, every process's log lines;
//! and the layout in `config/` names only channels and fields a log has.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use flight_log::foxglove::{ANNOTATIONS_CHANNEL, IMAGE_CHANNEL, LOG_CHANNEL};
use harness::{write_mission, ChildGuard, TempDir};
use runtime::{Bus, BusConfig, FramePublisher};
use shared_types::topics::{visit_topics, PAYLOAD_OBSERVATION, PLAN_DIAGNOSTICS, WAYPOINTS};
use shared_types::{
    FrameHeader, PayloadObservation, PixelFormat, PlanDiagnostics, Topic, TopicVisitor, TrackState,
    Waypoints, WireMessage,
};

const LOGGER: &str = env!("CARGO_BIN_EXE_logger");

fn start_logger(dir: &Path, prefix: &str) -> (ChildGuard, PathBuf) {
    let mission = write_mission(
        dir,
        prefix,
        "[logger]\ndir = \"logs\"\nflush_period_s = 0.5\n",
    )
    .unwrap();
    let output = dir.join("run.mcap");
    let mut cmd = Command::new(LOGGER);
    cmd.arg("--config")
        .arg(&mission)
        .arg("--output")
        .arg(&output);
    let logger = ChildGuard::spawn("logger", &mut cmd).unwrap();
    // The file appears once every topic is subscribed.
    let start = std::time::Instant::now();
    while !output.exists() {
        assert!(start.elapsed() < Duration::from_secs(20), "no log file");
        std::thread::sleep(Duration::from_millis(20));
    }
    (logger, output)
}

fn stop(mut logger: ChildGuard) {
    logger.signal(libc::SIGINT);
    assert!(logger
        .wait_timeout(Duration::from_secs(10))
        .unwrap()
        .success());
}

const FRAMES: u64 = 30;
/// 30 frames a second, on the frames' own clock.
const FRAME_NS: u64 = 33_333_333;
const PAYLOAD_PX: (f32, f32) = (400.0, 300.0);

/// A grey 640 × 480 frame with a red disk of radius 20 px at [`PAYLOAD_PX`].
fn frame_pixels() -> Vec<u8> {
    let mut rgb = vec![90u8; 640 * 480 * 3];
    for y in 0..480 {
        for x in 0..640 {
            let (dx, dy) = (x as f32 - PAYLOAD_PX.0, y as f32 - PAYLOAD_PX.1);
            if dx.hypot(dy) < 20.0 {
                rgb[(y * 640 + x) * 3..][..3].copy_from_slice(&[220, 20, 20]);
            }
        }
    }
    rgb
}

/// Sends a plan and waypoints, then [`FRAMES`] frames, each followed by its observation, as
/// a camera and tracker would.
fn fly_camera(prefix: &str) {
    let bus = Bus::open(&BusConfig::with_prefix(prefix), "test_camera").unwrap();
    let mut frames = FramePublisher::create(&bus).unwrap();
    let mut obs = bus.publisher(PAYLOAD_OBSERVATION).unwrap();
    let mut plan = bus.publisher(PLAN_DIAGNOSTICS).unwrap();
    let mut goals = bus.publisher(WAYPOINTS).unwrap();
    assert!(obs.wait_for_subscribers(1, Duration::from_secs(20)));
    let mut p = PlanDiagnostics {
        path_len: 3,
        ..Default::default()
    };
    p.path_u_px[..3].copy_from_slice(&[400.0, 420.0, 440.0]);
    p.path_v_px[..3].copy_from_slice(&[300.0, 290.0, 280.0]);
    plan.send(p).unwrap();
    let mut w = Waypoints {
        count: 2,
        started: 1,
        path_points: 10,
        ..Default::default()
    };
    w.u_px[..2].copy_from_slice(&[410.0, 450.0]);
    w.v_px[..2].copy_from_slice(&[300.0, 260.0]);
    goals.send(w).unwrap();
    // The logger has read them before the first frame (an idle process, half a second).
    std::thread::sleep(Duration::from_millis(500));
    let pixels = frame_pixels();
    let t0 = runtime::monotonic_ns();
    for seq in 0..FRAMES {
        let mut h = FrameHeader {
            frame_seq: seq,
            width_px: 640,
            height_px: 480,
            format: PixelFormat::Rgb8.to_wire(),
            ..Default::default()
        };
        h.header.stamp_ns = t0 + seq * FRAME_NS;
        frames.send(h, &pixels).unwrap();
        let mut o = PayloadObservation {
            frame_seq: seq,
            frame_stamp_ns: h.header.stamp_ns,
            u_px: PAYLOAD_PX.0,
            v_px: PAYLOAD_PX.1,
            area_px: 1256.0,
            track_state: TrackState::Stable.to_wire(),
            ..Default::default()
        };
        o.header.stamp_ns = h.header.stamp_ns;
        obs.send(o).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    runtime::linger();
}

fn json(data: &[u8]) -> serde_json::Value {
    serde_json::from_slice(data).unwrap()
}

fn time_ns(t: &serde_json::Value) -> u64 {
    t["sec"].as_u64().unwrap() * 1_000_000_000 + t["nsec"].as_u64().unwrap()
}

#[test]
fn camera_frames_become_jpeg_images_annotated_on_their_own_timestamps() {
    use base64::Engine as _;
    let tmp = TempDir::new("logger_foxglove").unwrap();
    let domain = harness::DomainGuard::new("logger_fox");
    let prefix = domain.prefix().to_owned();
    let (logger, output) = start_logger(tmp.path(), &prefix);
    fly_camera(&prefix);
    std::thread::sleep(Duration::from_millis(300));
    stop(logger);

    let mut images = Vec::new();
    let mut annotations = BTreeMap::new();
    let mut logged = Vec::new();
    flight_log::read_log(&output, |m| {
        if m.topic == IMAGE_CHANNEL.topic {
            images.push(json(m.data));
        } else if m.topic == ANNOTATIONS_CHANNEL.topic {
            let a = json(m.data);
            annotations.insert(time_ns(&a["timestamp"]), a);
        } else if m.topic == LOG_CHANNEL.topic {
            logged.push(json(m.data));
        }
    })
    .unwrap();

    // At 10 images a second, every third frame of 30 a second (each 100 ms of frame time).
    assert!(images.len() >= 5, "{} images", images.len());
    let stamps: Vec<u64> = images.iter().map(|i| time_ns(&i["timestamp"])).collect();
    for pair in stamps.windows(2) {
        let gap = pair[1] - pair[0];
        assert_eq!(gap % FRAME_NS, 0, "images are frames: {stamps:?}");
        assert!(gap >= 3 * FRAME_NS, "at most 10 a second: {stamps:?}");
    }
    for image in &images {
        assert_eq!(image["format"], "jpeg");
        let jpeg = base64::engine::general_purpose::STANDARD
            .decode(image["data"].as_str().unwrap())
            .unwrap();
        let mut decoder = zune_jpeg::JpegDecoder::new(std::io::Cursor::new(&jpeg));
        let rgb = decoder.decode().unwrap();
        let info = decoder.info().unwrap();
        // Halved to 320 × 240: the red disk is at (200, 150), the grey around it.
        assert_eq!((info.width, info.height), (320, 240));
        let px = |x: usize, y: usize| &rgb[(y * 320 + x) * 3..][..3];
        assert!(
            px(200, 150)[0] > 170 && px(200, 150)[1] < 70,
            "{:?}",
            px(200, 150)
        );
        assert!(px(20, 20).iter().all(|&c| (70..=110).contains(&c)));
    }
    // Each image has its annotations, on its timestamp, in its pixels.
    for stamp in &stamps {
        let a = annotations.get(stamp).expect("every image is annotated");
        let circles = a["circles"].as_array().unwrap();
        let payload = &circles[0];
        assert_eq!(time_ns(&payload["timestamp"]), *stamp);
        assert_eq!(payload["position"]["x"], 200.0);
        assert_eq!(payload["position"]["y"], 150.0);
        assert!(
            payload["outline_color"]["g"].as_f64().unwrap() > 0.5,
            "stable: green"
        );
        assert_eq!(circles[1]["position"]["x"], 205.0, "the current waypoint");
        let points = a["points"].as_array().unwrap();
        assert_eq!(points[0]["points"][0]["x"], 225.0, "the next waypoint");
        assert_eq!(points[1]["type"], 3, "the predicted path: a line strip");
        assert_eq!(points[1]["points"].as_array().unwrap().len(), 3);
        assert!(a["texts"][0]["text"]
            .as_str()
            .unwrap()
            .starts_with("stable"));
    }
    // The logger's own log lines, through its tracing output.
    assert!(
        logged
            .iter()
            .any(|l| l["name"] == "logger"
                && l["message"].as_str().unwrap().starts_with("recording")),
        "{logged:?}"
    );
    assert!(logged.iter().all(|l| l["level"].as_u64().unwrap() >= 1));
}

/// Every channel a log has, with its JSON Schema.
fn log_schemas() -> BTreeMap<String, serde_json::Value> {
    struct Schemas(BTreeMap<String, serde_json::Value>);
    impl TopicVisitor for Schemas {
        fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
            let schema = serde_json::from_str(&T::json_schema()).unwrap();
            self.0.insert(topic.info.name.to_owned(), schema);
        }
    }
    let mut schemas = Schemas(BTreeMap::new());
    visit_topics(&mut schemas);
    for c in [
        IMAGE_CHANNEL,
        ANNOTATIONS_CHANNEL,
        LOG_CHANNEL,
        flight_log::foxglove::TRACKING_ERROR_CHANNEL,
    ] {
        schemas
            .0
            .insert(c.topic.to_owned(), serde_json::from_str(c.schema).unwrap());
    }
    schemas.0
}

/// A Foxglove message path (`"topic"{filter}.field[0]`) as (topic, field names).
fn parse_path(path: &str) -> (String, Vec<String>) {
    let rest = path.strip_prefix('"').expect("topics are quoted");
    let (topic, mut rest) = rest.split_once('"').unwrap();
    if let Some(r) = rest.strip_prefix('{') {
        rest = r.split_once('}').unwrap().1;
    }
    let fields = rest
        .split('.')
        .filter(|f| !f.is_empty())
        .map(|f| f.split('[').next().unwrap().to_owned())
        .collect();
    (topic.to_owned(), fields)
}

#[test]
fn the_foxglove_layout_names_only_channels_and_fields_a_log_has() {
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(harness::workspace_root().join("config/foxglove_layout.json"))
            .unwrap(),
    )
    .unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let mut named = Vec::new();
    for (id, panel) in panels {
        if let Some(image) = panel.get("imageMode") {
            named.push((image["imageTopic"].as_str().unwrap().to_owned(), vec![]));
            for topic in image["annotations"].as_object().unwrap().keys() {
                named.push((topic.clone(), vec![]));
            }
        }
        if let Some(topic) = panel.get("topicToRender") {
            named.push((topic.as_str().unwrap().to_owned(), vec![]));
        }
        for p in panel
            .get("paths")
            .and_then(|p| p.as_array())
            .into_iter()
            .flatten()
        {
            named.push(parse_path(p["value"].as_str().unwrap()));
        }
        assert!(id.contains('!'), "panel ids are Type!name: {id}");
    }
    assert!(named.len() >= 8, "{named:?}");

    // The channels of a real log, from the logger binary.
    let tmp = TempDir::new("logger_layout").unwrap();
    let domain = harness::DomainGuard::new("logger_layout");
    let (logger, output) = start_logger(tmp.path(), domain.prefix());
    stop(logger);
    let summary = flight_log::read_log(&output, |_| {}).unwrap();
    let schemas = log_schemas();
    for (topic, fields) in &named {
        let channel = summary.channels.iter().find(|c| &c.topic == topic);
        assert!(
            channel.is_some(),
            "{topic} is not a channel of a log: {summary}"
        );
        let mut schema = &schemas[topic];
        for f in fields {
            schema = schema["properties"]
                .get(f)
                .unwrap_or_else(|| panic!("{topic} has no field {f}"));
            if let Some(items) = schema.get("items") {
                schema = items;
            }
        }
    }
    let schema_of = |t: &str| {
        &summary
            .channels
            .iter()
            .find(|c| c.topic == t)
            .unwrap()
            .schema
    };
    assert_eq!(schema_of(IMAGE_CHANNEL.topic), "foxglove.CompressedImage");
    assert_eq!(
        schema_of(ANNOTATIONS_CHANNEL.topic),
        "foxglove.ImageAnnotations"
    );
    assert_eq!(schema_of(LOG_CHANNEL.topic), "foxglove.Log");
}
