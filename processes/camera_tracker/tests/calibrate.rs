//! `camera_tracker calibrate` on a recording of rendered frames (raw RGB, or MJPEG as a
//! webcam records it): the TOML it prints tracks the payload, the preview is a PNG, and a
//! source it cannot read is a clear error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use nalgebra::Vector3;
use sim::{Camera, CameraParams, FrameRenderer, NoiseStreams, RenderParams};
use vision::{BlobTracker, FrameSource, HsvRange, MjpegReplay, TrackerConfig, VideoFrame};

const TRACKER: &str = env!("CARGO_BIN_EXE_camera_tracker");

#[test]
fn the_printed_bounds_track_the_payload_of_the_recording_they_came_from() {
    let tmp = harness::TempDir::new("calibrate").unwrap();
    let truths = rendered(4);
    let (mut raw, mut stamps) = (Vec::new(), String::new());
    for (i, (rgb, _)) in truths.iter().enumerate() {
        raw.extend_from_slice(rgb);
        stamps.push_str(&format!("{}\n", i as u64 * 33_333_333));
    }
    std::fs::write(tmp.path().join("clip.rgb"), &raw).unwrap();
    std::fs::write(tmp.path().join("clip.txt"), stamps).unwrap();
    let (mission, preview) = (tmp.path().join("mission.toml"), tmp.path().join("mask.png"));
    let (hsv, mut tracker) = calibrated(
        &mission,
        "{ kind = \"raw\", path = \"clip.rgb\", width = 640, height = 480, \
         timestamps = \"clip.txt\" }",
    );
    for (rgb, truth) in &truths {
        let d = tracker.detect(rgb, 640, 480).expect("payload found");
        assert!(
            (d.u_px - truth.u_px).abs() < 0.5 && (d.v_px - truth.v_px).abs() < 0.5,
            "{hsv:?}: ({:.2}, {:.2}) vs ({:.2}, {:.2})",
            d.u_px,
            d.v_px,
            truth.u_px,
            truth.v_px
        );
    }
    assert_eq!(&std::fs::read(&preview).unwrap()[1..4], b"PNG");

    // Shared-memory frames cannot be calibrated on; a bad region is named.
    std::fs::write(&mission, "[camera_tracker]\nsource = { kind = \"shm\" }\n").unwrap();
    let out = Command::new(TRACKER)
        .arg("--config")
        .arg(&mission)
        .arg("calibrate")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("shared memory") && err.contains("recording"),
        "{err}"
    );
    let out = Command::new(TRACKER)
        .arg("--config")
        .arg(&mission)
        .args(["calibrate", "--region", "10,20,0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--region"));
}

/// Three rendered frames of the payload at different places (the sensor noise of `seed`),
/// with where it is in each.
fn rendered(seed: u64) -> Vec<(Vec<u8>, sim::Blob)> {
    let mut r = FrameRenderer::new(
        RenderParams::default(),
        Camera::new(CameraParams::default()),
        &NoiseStreams::new(seed),
    );
    [
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(-0.4, 0.2, 1.2),
        Vector3::new(0.3, -0.5, 0.9),
    ]
    .iter()
    .map(|p| {
        let (frame, blob) = r.render(p);
        (frame.rgb.clone(), blob.unwrap())
    })
    .collect()
}

/// Writes `mission` with this `[camera_tracker] source`, and returns what `camera_tracker
/// calibrate` proposes from it (it must succeed; its preview goes beside the mission, as
/// `mask.png`) and a tracker with those bounds.
fn calibrated(mission: &std::path::Path, source: &str) -> (HsvRange, BlobTracker) {
    std::fs::write(mission, format!("[camera_tracker]\nsource = {source}\n")).unwrap();
    let preview = mission.with_file_name("mask.png");
    let out = Command::new(TRACKER)
        .arg("calibrate")
        .arg("--config")
        .arg(mission)
        .arg("--preview")
        .arg(&preview)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table: toml::Table = toml::from_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    let hsv: HsvRange = table["camera_tracker"]["tracker"]["hsv"]
        .clone()
        .try_into()
        .unwrap();
    let tracker = BlobTracker::new(TrackerConfig {
        hsv,
        ..Default::default()
    });
    (hsv, tracker)
}

#[test]
fn an_mjpeg_recording_calibrates_too_and_its_bounds_track_its_decoded_frames() {
    let tmp = harness::TempDir::new("calibrate_mjpeg").unwrap();
    let frames = rendered(5);
    let mut stream = Vec::new();
    for (rgb, _) in &frames {
        jpeg_encoder::Encoder::new(&mut stream, 85)
            .encode(rgb, 640, 480, jpeg_encoder::ColorType::Rgb)
            .unwrap();
    }
    let clip = tmp.path().join("clip.mjpeg");
    std::fs::write(&clip, &stream).unwrap();
    let mission = tmp.path().join("mission.toml");
    let (hsv, mut tracker) = calibrated(
        &mission,
        "{ kind = \"mjpeg\", path = \"clip.mjpeg\", fps = 30 }",
    );
    let mut src = MjpegReplay::open(&clip, 30.0).unwrap();
    let mut frame = VideoFrame::default();
    for (_, truth) in &frames {
        assert!(src.next_frame(&mut frame).unwrap());
        let d = tracker
            .detect(&frame.rgb, frame.width, frame.height)
            .expect("payload found in the decoded frame");
        assert!(
            (d.u_px - truth.u_px).abs() < 1.0 && (d.v_px - truth.v_px).abs() < 1.0,
            "{hsv:?}: ({:.2}, {:.2}) vs ({:.2}, {:.2})",
            d.u_px,
            d.v_px,
            truth.u_px,
            truth.v_px
        );
    }
}
