//! The tracker on the simulator's rendered frames, against the renderer's exact blob.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use sim::{Camera, CameraParams, FrameRenderer, NoiseStreams, RenderParams};
use vision::{BlobTracker, GateConfig, TrackGate, Tracked, TrackerConfig};

#[test]
fn centroid_within_half_a_pixel_and_area_within_5_percent_on_rendered_frames() {
    let mut tracker = BlobTracker::new(TrackerConfig::default());
    let mut checked = 0;
    for (i, (p, gain, gradient)) in [
        (Vector3::new(0.0, 0.0, 1.0), 1.0, 0.15),
        (Vector3::new(-0.63, 0.4, 1.37), 0.8, 0.15),
        (Vector3::new(0.41, -0.8, 0.72), 1.2, 0.3),
        (Vector3::new(1.1, 1.5, 1.6), 1.0, 0.0),
        (Vector3::new(-0.5, -0.5, 0.8), 0.7, 0.25),
        (Vector3::new(0.2, 1.0, 1.5), 1.1, 0.1),
    ]
    .into_iter()
    .enumerate()
    {
        let params = RenderParams {
            light_gain: gain,
            light_gradient: gradient,
            ..Default::default()
        };
        let mut r = FrameRenderer::new(
            params,
            Camera::new(CameraParams::default()),
            &NoiseStreams::new(i as u64),
        );
        let (frame, truth) = r.render(&p);
        let truth = truth.expect("in view");
        let d = tracker
            .detect(
                &frame.rgb,
                frame.width_px as usize,
                frame.height_px as usize,
            )
            .expect("payload found");
        assert!(
            (d.u_px - truth.u_px).abs() < 0.5 && (d.v_px - truth.v_px).abs() < 0.5,
            "at {p:?}: ({:.2}, {:.2}) vs ({:.2}, {:.2})",
            d.u_px,
            d.v_px,
            truth.u_px,
            truth.v_px
        );
        assert!(
            ((d.area_px - truth.area_px) / truth.area_px).abs() < 0.05,
            "at {p:?}: area {} vs {:.1}",
            d.area_px,
            truth.area_px
        );
        checked += 1;
    }
    assert_eq!(checked, 6);
}

#[test]
fn the_wall_alone_and_an_out_of_view_payload_give_no_blob() {
    let mut r = FrameRenderer::new(
        RenderParams {
            noise_sigma: 8.0,
            ..Default::default()
        },
        Camera::new(CameraParams::default()),
        &NoiseStreams::new(4),
    );
    let (frame, truth) = r.render(&Vector3::new(6.0, 0.0, 1.0));
    assert!(truth.is_none());
    let mut tracker = BlobTracker::new(TrackerConfig::default());
    assert!(tracker.detect(&frame.rgb, 640, 480).is_none());
    // A frame of the wrong size is no blob, not a panic.
    assert!(tracker.detect(&frame.rgb[..1000], 640, 480).is_none());
    assert_eq!(tracker.track(&[], 0, 0), Tracked::None);
}

#[test]
fn the_largest_blob_wins_over_a_smaller_orange_thing() {
    let (w, h) = (64usize, 48usize);
    let mut rgb = vec![180u8; w * h * 3];
    let mut paint = |x0: usize, y0: usize, s: usize| {
        for y in y0..y0 + s {
            for x in x0..x0 + s {
                rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[235, 110, 30]);
            }
        }
    };
    paint(5, 5, 6); // 36 px
    paint(30, 20, 10); // 100 px, centre (35, 25)
    let mut tracker = BlobTracker::new(TrackerConfig::default());
    let d = tracker.detect(&rgb, w, h).unwrap();
    assert_eq!(d.area_px, 100.0);
    assert_eq!((d.u_px, d.v_px), (35.0, 25.0));
}

#[test]
fn a_track_is_stable_after_6_consistent_frames_rejects_jumps_holds_then_loses() {
    let mut g = TrackGate::new(GateConfig::default());
    let at = |u: f64| Some((u, 100.0, 300.0));
    for i in 0..5 {
        assert!(
            matches!(g.update(at(100.0 + i as f64)), Tracked::Acquiring { .. }),
            "{i}"
        );
    }
    assert!(matches!(g.update(at(105.0)), Tracked::Stable { .. }));
    assert!(
        matches!(g.update(at(140.0)), Tracked::Stable { .. }),
        "a 35 px step is consistent"
    );
    // A 60 px jump is rejected: acquisition starts again from there.
    assert!(matches!(g.update(at(200.0)), Tracked::Acquiring { .. }));
    for _ in 0..5 {
        g.update(at(200.0));
    }
    let Tracked::Stable { u_px, .. } = g.update(at(201.0)) else {
        panic!("stable again after 6 consistent frames");
    };
    assert_eq!(u_px, 201.0);
    // Dropouts: held 3 frames at the last stable place, then lost.
    for _ in 0..3 {
        assert_eq!(
            g.update(None),
            Tracked::Held {
                u_px: 201.0,
                v_px: 100.0,
                area_px: 300.0
            }
        );
    }
    assert_eq!(g.update(None), Tracked::None);
    // After a held dropout the track continues stable if the blob is back near it.
    for _ in 0..6 {
        g.update(at(300.0));
    }
    g.update(None);
    assert!(matches!(g.update(at(310.0)), Tracked::Stable { .. }));
}
