//! The camera model and the determinism of the simulated observation stream.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use shared_types::{PayloadObservation, TrackState, WireMessage};
use sim::{Camera, CameraParams, SimWorld, SimWorldParams, TrackerNoiseParams};

#[test]
fn the_blob_area_falls_with_the_square_of_the_depth_within_2_percent() {
    let cam = Camera::new(CameraParams::default());
    let at = |depth: f64| {
        let y = depth + CameraParams::default().position_m[1];
        cam.project(&Vector3::new(0.1, y, 1.1)).unwrap()
    };
    let near = at(1.5);
    for depth in [2.0, 2.5, 4.0, 6.0] {
        let far = at(depth);
        let ratio = near.area_px / far.area_px;
        let expected = (depth / 1.5).powi(2);
        assert!(
            ((ratio - expected) / expected).abs() < 0.02,
            "depth {depth}: {ratio} vs {expected}"
        );
    }
    // The image axes: +x is right (u grows), +z is up (v falls), the centre is the centre.
    let c = CameraParams::default();
    let centre = cam
        .project(&Vector3::new(c.position_m[0], 0.0, c.position_m[2]))
        .unwrap();
    assert_eq!((centre.u_px, centre.v_px), (320.0, 240.0));
    let right_up = cam.project(&Vector3::new(0.2, 0.0, 1.2)).unwrap();
    assert!(right_up.u_px > 320.0 && right_up.v_px < 240.0);
}

#[test]
fn a_payload_out_of_frame_or_behind_the_camera_gives_no_observation() {
    let cam = Camera::new(CameraParams::default());
    assert!(
        cam.project(&Vector3::new(5.0, 0.0, 1.0)).is_none(),
        "far right"
    );
    assert!(
        cam.project(&Vector3::new(0.0, 0.0, 4.0)).is_none(),
        "far above"
    );
    assert!(
        cam.project(&Vector3::new(0.0, -3.0, 1.0)).is_none(),
        "behind"
    );

    // In the world: fly the payload out to the right; the track is lost, not clamped.
    let mut w = SimWorld::new(
        SimWorldParams {
            tracker: TrackerNoiseParams::noiseless(),
            ..Default::default()
        },
        1,
    )
    .unwrap();
    w.advance(Vector3::zeros(), 0.5, |_| {});
    assert_eq!(w.observation(0).track(), Some(TrackState::Stable));
    let mut states = Vec::new();
    for _ in 0..40 {
        w.advance(Vector3::new(1.0, 0.0, 0.0), 0.25, |o| {
            states.push(o.track())
        });
    }
    assert_eq!(w.observation(41).track(), Some(TrackState::None));
    assert!(
        states.contains(&Some(TrackState::Held)),
        "a brief hold before the loss"
    );
    let o = w.observation(41);
    assert_eq!((o.u_px, o.v_px, o.area_px), (0.0, 0.0, 0.0));
}

/// Observations of 40 ticks flown with a fixed pseudo-random command sequence.
fn flight(seed: u64) -> Vec<PayloadObservation> {
    let mut w = SimWorld::new(
        SimWorldParams {
            wind_sigma_mps: 0.2,
            ..Default::default()
        },
        seed,
    )
    .unwrap();
    let mut frames = Vec::new();
    for k in 0..40u64 {
        let c = ((k * 37) % 11) as f64 / 10.0 - 0.5;
        w.advance(Vector3::new(c, 0.0, -c / 2.0), 0.25, |o| frames.push(*o));
        frames.push(w.observation(k));
    }
    frames
}

fn bytes(obs: &[PayloadObservation]) -> Vec<String> {
    obs.iter().map(|o| o.to_json()).collect()
}

#[test]
fn the_same_seed_gives_identical_observations_and_another_seed_other_noise() {
    let (a, b, c) = (flight(11), flight(11), flight(12));
    // 10 s of 30 Hz frames plus one tick observation per tick.
    assert_eq!(a.len(), 300 + 40);
    assert_eq!(bytes(&a), bytes(&b));
    // Bit for bit, not just as rendered.
    assert!(a
        .iter()
        .zip(&b)
        .all(|(x, y)| x.u_px.to_bits() == y.u_px.to_bits()
            && x.area_px.to_bits() == y.area_px.to_bits()));
    let differing = a.iter().zip(&c).filter(|(x, y)| x.u_px != y.u_px).count();
    assert!(
        differing > a.len() / 2,
        "only {differing} of {} differ",
        a.len()
    );
}

#[test]
fn tracker_noise_has_the_configured_spread_and_integer_quantisation() {
    let mut w = SimWorld::new(SimWorldParams::default(), 5).unwrap();
    let mut us = Vec::new();
    let mut areas = Vec::new();
    w.advance(Vector3::zeros(), 20.0, |o| {
        if o.track() == Some(TrackState::Stable) {
            us.push(o.u_px as f64);
            areas.push(o.area_px as f64);
        }
    });
    assert!(us.len() > 500, "{}", us.len());
    assert!(
        us.iter().all(|u| u.fract() == 0.0),
        "centroids are whole pixels"
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let sd = |v: &[f64]| {
        let m = mean(v);
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    // 1 px Gaussian noise, rounded: about sqrt(1 + 1/12) px.
    assert!((0.85..1.2).contains(&sd(&us)), "u spread {}", sd(&us));
    let rel = sd(&areas) / mean(&areas);
    assert!((0.07..0.13).contains(&rel), "area spread {rel}");
    // About 1 % single dropouts plus bursts: most frames are seen.
    let frames = (20.0 * 30.0) as usize;
    assert!(
        us.len() < frames && us.len() > frames * 9 / 10,
        "{}",
        us.len()
    );
}
