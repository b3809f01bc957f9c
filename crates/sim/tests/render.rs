//! Rendered frames carry the payload where the camera model says, at the size it says.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use sim::{Camera, CameraParams, Frame, FrameRenderer, NoiseStreams, RenderParams};

/// A minimal colour-threshold detector (the real tracker is the camera_tracker's): pixels
/// whose chromaticity is nearer the payload's orange than the grey wall's (a brightness-free
/// test, like a hue threshold), their count and the mean of their centres.
fn detect(f: &Frame) -> Option<(f64, f64, f64)> {
    let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
    for y in 0..f.height_px as usize {
        for x in 0..f.width_px as usize {
            let i = (y * f.width_px as usize + x) * 3;
            let (r, g, b) = (f.rgb[i] as i32, f.rgb[i + 1] as i32, f.rgb[i + 2] as i32);
            // (r − b) / (r + g + b): about 0.55 for the payload, 0.01 for the wall.
            if (r - b) as f64 > 0.28 * (r + g + b).max(1) as f64 {
                n += 1.0;
                su += x as f64 + 0.5;
                sv += y as f64 + 0.5;
            }
        }
    }
    (n > 0.0).then(|| (su / n, sv / n, n))
}

#[test]
fn the_rendered_blob_matches_the_projection_within_half_a_pixel_and_5_percent() {
    let cam = CameraParams::default();
    let mut r = FrameRenderer::new(
        RenderParams::default(),
        Camera::new(cam.clone()),
        &NoiseStreams::new(3),
    );
    for (p, gain) in [
        (Vector3::new(0.0, 0.0, 1.0), 1.0),
        (Vector3::new(-0.63, 0.4, 1.37), 0.8),
        (Vector3::new(0.41, -0.8, 0.72), 1.2),
        (Vector3::new(1.1, 1.5, 1.6), 1.0),
    ] {
        let params = RenderParams {
            light_gain: gain,
            ..Default::default()
        };
        let mut r2 = FrameRenderer::new(params, Camera::new(cam.clone()), &NoiseStreams::new(3));
        let (frame, truth) = r2.render(&p);
        let truth = truth.expect("in view");
        let (u, v, area) = detect(frame).expect("payload visible");
        assert!(
            (u - truth.u_px).abs() < 0.5 && (v - truth.v_px).abs() < 0.5,
            "at {p:?}: ({u:.2}, {v:.2}) vs ({:.2}, {:.2})",
            truth.u_px,
            truth.v_px
        );
        assert!(
            ((area - truth.area_px) / truth.area_px).abs() < 0.05,
            "at {p:?}: area {area} vs {:.1}",
            truth.area_px
        );
    }
    // Out of view: nothing orange.
    let (frame, truth) = r.render(&Vector3::new(5.0, 0.0, 1.0));
    assert!(truth.is_none());
    assert!(detect(frame).is_none());
}

#[test]
fn frames_are_reproducible_for_a_seed_and_noisy_across_seeds() {
    let cam = Camera::new(CameraParams::default());
    let p = Vector3::new(0.1, 0.2, 1.1);
    let frame = |seed| {
        FrameRenderer::new(
            RenderParams::default(),
            cam.clone(),
            &NoiseStreams::new(seed),
        )
        .render(&p)
        .0
        .clone()
    };
    assert_eq!(frame(1), frame(1));
    let (a, b) = (frame(1), frame(2));
    let differing = a.rgb.iter().zip(&b.rgb).filter(|(x, y)| x != y).count();
    assert!(
        differing > a.rgb.len() / 2,
        "sensor noise differs between seeds"
    );
    assert_eq!(a.rgb.len(), 640 * 480 * 3);
}
