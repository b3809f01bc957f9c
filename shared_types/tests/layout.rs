//! The wire contract's layout: sizes, alignments, no hidden padding, self-description.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use shared_types::topics::{visit_topics, ALL_TOPICS};
use shared_types::*;

/// Fixed (size, align) of every wire type: a change here is a wire-format change and must
/// come with a new `::vN` type name.
fn expected_layout<T: WireMessage>() -> (usize, usize) {
    match T::TYPE_NAME {
        "latent_flight::PayloadObservation::v1" => (56, 8),
        "latent_flight::DroneTelemetry::v1" => (96, 8),
        "latent_flight::VelocityCommand::v1" => (72, 8),
        "latent_flight::LatentEstimate::v2" => (80, 8),
        "latent_flight::PlanDiagnostics::v2" => (264, 8),
        "latent_flight::Waypoints::v1" => (232, 8),
        "latent_flight::TaskEvent::v1" => (64, 8),
        "latent_flight::Health::v1" => (104, 8),
        "latent_flight::SimGroundTruth::v3" => (152, 8),
        "latent_flight::QuadcopterSample::v1" => (104, 8),
        "latent_flight::LogLine::v1" => (392, 8),
        "latent_flight::ClockProbe::v1" => (40, 8),
        "latent_flight::ClockReply::v1" => (64, 8),
        "latent_flight::ClockOffset::v2" => (64, 8),
        other => panic!("no expected layout for {other}"),
    }
}

struct LayoutCheck {
    checked: usize,
}

impl TopicVisitor for LayoutCheck {
    fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
        let name = T::TYPE_NAME;
        assert_eq!(topic.info.type_name, name);
        assert_eq!(
            (size_of::<T>(), align_of::<T>()),
            expected_layout::<T>(),
            "{name}"
        );

        // No implicit padding: fields tile the struct exactly, in order. Padding would be
        // uninitialised bytes in shared memory and a layout that depends on the compiler.
        let mut end = 0;
        for f in T::FIELDS {
            assert_eq!(f.offset, end, "{name}.{} leaves a gap before it", f.name);
            end = f.offset + f.ty.size();
            assert!(
                !f.doc.trim().is_empty(),
                "{name}.{} is undocumented",
                f.name
            );
        }
        assert_eq!(end, size_of::<T>(), "{name} has trailing padding");
        assert_eq!(
            T::FIELDS[0].name,
            "header",
            "{name} must start with the header"
        );

        // JSON rendering parses and has exactly the described fields.
        let mut msg = T::default();
        msg.header_mut().step = 7;
        let json: serde_json::Value = serde_json::from_str(&msg.to_json()).unwrap();
        let obj = json.as_object().unwrap();
        assert_eq!(obj.len(), T::FIELDS.len(), "{name}");
        for f in T::FIELDS {
            assert!(
                obj.contains_key(f.name),
                "{name}.{} missing in JSON",
                f.name
            );
        }
        assert_eq!(json["header"]["step"], 7);
        // And back, field for field.
        let back = T::from_json(msg.to_json().as_bytes()).unwrap();
        assert_eq!(back.to_json(), msg.to_json());

        // The schema parses and describes every field.
        let schema: serde_json::Value = serde_json::from_str(&T::json_schema()).unwrap();
        assert_eq!(schema["title"], name);
        assert_eq!(
            schema["properties"].as_object().unwrap().len(),
            T::FIELDS.len()
        );
        assert_eq!(schema["properties"]["header"]["type"], "object");
        self.checked += 1;
    }
}

#[test]
fn every_topic_type_has_a_fixed_padding_free_self_described_layout() {
    let mut check = LayoutCheck { checked: 0 };
    visit_topics(&mut check);
    assert_eq!(check.checked, ALL_TOPICS.len());
    assert_eq!(ALL_TOPICS.len(), 14);
}

#[test]
fn header_layout_is_three_u64() {
    assert_eq!((size_of::<Header>(), align_of::<Header>()), (24, 8));
    let names: Vec<_> = Header::FIELDS.iter().map(|f| f.name).collect();
    assert_eq!(names, ["step", "stamp_ns", "seq"]);
}

#[test]
fn topic_names_and_types_are_unique() {
    for (i, a) in ALL_TOPICS.iter().enumerate() {
        for b in &ALL_TOPICS[i + 1..] {
            assert_ne!(a.name, b.name);
            assert_ne!(a.type_name, b.type_name);
        }
        assert!(a.name.starts_with("latent_flight/"));
        assert_eq!(topics::topic_by_name(a.name), Some(a));
    }
    assert_eq!(topics::topic_by_name("latent_flight/nope"), None);
}

#[test]
fn units_are_in_the_schema_descriptions() {
    let schema: serde_json::Value =
        serde_json::from_str(&PayloadObservation::json_schema()).unwrap();
    let d = schema["properties"]["u_px"]["description"]
        .as_str()
        .unwrap();
    assert!(d.ends_with("[px]"), "{d}");
    let d = schema["properties"]["path_u_px"]["type"].clone();
    assert!(d.is_null(), "PayloadObservation has no path");
    let plan: serde_json::Value = serde_json::from_str(&PlanDiagnostics::json_schema()).unwrap();
    assert_eq!(plan["properties"]["path_u_px"]["type"], "array");
    assert_eq!(plan["properties"]["path_u_px"]["maxItems"], MAX_PATH_POINTS);
}

#[test]
fn non_finite_floats_render_as_json_null() {
    let obs = PayloadObservation {
        u_px: f32::NAN,
        v_px: f32::INFINITY,
        area_px: 12.5,
        ..Default::default()
    };
    let json: serde_json::Value = serde_json::from_str(&obs.to_json()).unwrap();
    assert!(json["u_px"].is_null());
    assert!(json["v_px"].is_null());
    assert_eq!(json["area_px"], 12.5);
}

#[test]
fn enums_round_trip_and_reject_unknown_bytes() {
    for s in TrackState::ALL {
        assert_eq!(TrackState::from_wire(s.to_wire()), Some(*s));
    }
    assert_eq!(TrackState::from_wire(200), None);
    let obs = PayloadObservation {
        track_state: 9,
        ..Default::default()
    };
    assert_eq!(obs.track(), None);
    assert!(TaskEventKind::Pickup.flushes_adaptation());
    assert!(!TaskEventKind::PathStart.flushes_adaptation());
    assert_eq!(CommandSource::from_wire(1), Some(CommandSource::Failsafe));
}

#[test]
fn text32_truncates_on_a_char_boundary_and_escapes_in_json() {
    let long = "ééééééééééééééééééé"; // 38 bytes
    let t = Text32::new(long);
    assert_eq!(t.as_str(), "éééééééééééééééé"); // 32 bytes
    let t = Text32::new("a\"b");
    let mut out = String::new();
    t.write_json(&mut out);
    assert_eq!(out, "\"a\\\"b\"");
    // Every capacity is the same type's code: cut at its own size.
    let line = "é".repeat(200); // 400 bytes
    assert_eq!(Text256::new(&line).as_str(), "é".repeat(128));
    assert_eq!(Text64::new(&line).as_str().len(), 64);
    assert_eq!(size_of::<Text256>(), 256);
}

#[test]
fn json_reads_back_into_the_same_message_and_bad_json_is_an_error() {
    let mut obs = PayloadObservation {
        u_px: 101.5,
        v_px: f32::NAN,
        area_px: 3.0,
        track_state: 2,
        frame_seq: u64::MAX,
        ..Default::default()
    };
    obs.header.seq = 9;
    let back = PayloadObservation::from_json(obs.to_json().as_bytes()).unwrap();
    assert_eq!(back.u_px, 101.5);
    assert!(back.v_px.is_nan());
    assert_eq!(
        (back.frame_seq, back.header.seq, back.track_state),
        (u64::MAX, 9, 2)
    );
    let e = PayloadObservation::from_json(br#"{"header":{"step":1}}"#).unwrap_err();
    assert!(e.contains("header: missing field stamp_ns"), "{e}");
    let e = PayloadObservation::from_json(
        obs.to_json()
            .replace("\"track_state\":2", "\"track_state\":300")
            .as_bytes(),
    )
    .unwrap_err();
    assert!(e.contains("track_state") && e.contains("u8"), "{e}");
    assert!(PayloadObservation::from_json(b"not json").is_err());
    let t = TaskEvent {
        label: Text32::new("pickup"),
        ..Default::default()
    };
    assert_eq!(
        TaskEvent::from_json(t.to_json().as_bytes())
            .unwrap()
            .label
            .as_str(),
        "pickup"
    );
}
