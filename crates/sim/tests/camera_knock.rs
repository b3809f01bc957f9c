//! A knocked camera: the payload leaves the image while the drone stays put, and comes back
//! when the camera is put back.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use shared_types::TrackState;
use sim::{CameraKnock, SimWorld, SimWorldParams, TrackerNoiseParams};

fn world(knocks: Vec<CameraKnock>) -> SimWorld {
    SimWorld::new(
        SimWorldParams {
            tracker: TrackerNoiseParams::noiseless(),
            camera_knocks: knocks,
            ..Default::default()
        },
        1,
    )
    .unwrap()
}

#[test]
fn a_knocked_camera_loses_the_payload_and_finds_it_again_when_put_back() {
    let knock = CameraKnock {
        from_s: 1.0,
        to_s: 2.0,
        offset_m: [-2.0, 0.0, 0.0],
    };
    let mut w = world(vec![knock]);
    let mut frames = Vec::new();
    w.advance_with(Vector3::zeros(), 3.0, |o, seen| {
        frames.push((o.frame_stamp_ns as f64 * 1e-9, o.track(), seen.copied()));
    });
    let at = |t: f64| frames.iter().rev().find(|f| f.0 <= t).unwrap();
    assert_eq!(at(0.95).1, Some(TrackState::Stable));
    // Moved 2 m left, the camera sees the payload 2 m further right: out of the image.
    assert_eq!(at(1.5).1, Some(TrackState::None));
    let (before, during) = (at(0.95).2.unwrap(), at(1.5).2.unwrap());
    assert!(
        (during.x - before.x - 2.0).abs() < 0.05,
        "{before} → {during}"
    );
    assert_eq!(at(2.9).1, Some(TrackState::Stable));
    // The drone itself was not moved: the truth is the same as a world never knocked.
    let mut calm = world(Vec::new());
    calm.advance(Vector3::zeros(), 3.0, |_| {});
    assert_eq!(calm.ground_truth(0), w.ground_truth(0));
}

#[test]
fn a_knock_that_is_no_interval_is_refused() {
    let bad = CameraKnock {
        from_s: 2.0,
        to_s: 1.0,
        offset_m: [1.0, 0.0, 0.0],
    };
    let err = SimWorld::new(
        SimWorldParams {
            camera_knocks: vec![bad],
            ..Default::default()
        },
        1,
    )
    .unwrap_err();
    assert!(err.to_string().contains("camera_knocks"), "{err}");
}
