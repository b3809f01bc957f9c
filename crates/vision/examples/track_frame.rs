//! Per-frame time of the tracker at 640×480 on one core, on rendered frames of a moving
//! payload. `cargo run --release -p vision --example track_frame [-- --frames N]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use nalgebra::Vector3;
use sim::{Camera, CameraParams, FrameRenderer, NoiseStreams, RenderParams};
use vision::{BlobTracker, TrackerConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let frames: usize = args
        .iter()
        .position(|a| a == "--frames")
        .and_then(|i| args.get(i + 1))
        .map_or(300, |n| n.parse().expect("--frames N"));
    let mut renderer = FrameRenderer::new(
        RenderParams::default(),
        Camera::new(CameraParams::default()),
        &NoiseStreams::new(1),
    );
    // Render first, so only the tracker is timed.
    let rendered: Vec<Vec<u8>> = (0..frames)
        .map(|i| {
            let t = i as f64 / 30.0;
            let p = Vector3::new(
                0.5 * (0.7 * t).sin(),
                0.3 * (0.3 * t).cos(),
                1.2 + 0.3 * t.cos(),
            );
            renderer.render(&p).0.rgb.clone()
        })
        .collect();
    let mut tracker = BlobTracker::new(TrackerConfig::default());
    let mut times_ms = Vec::with_capacity(frames);
    let mut found = 0;
    for rgb in &rendered {
        let start = Instant::now();
        let d = tracker.detect(rgb, 640, 480);
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
        found += usize::from(d.is_some());
    }
    times_ms.sort_by(f64::total_cmp);
    let q = |p: f64| times_ms[((p * (frames - 1) as f64).round() as usize).min(frames - 1)];
    println!(
        "camera tracker, 640×480 RGB8, one thread, {frames} frames ({found} with the payload)"
    );
    println!("| stage            | p50 ms | p99 ms | max ms |");
    println!("|------------------|--------|--------|--------|");
    println!(
        "| detect per frame | {:6.2} | {:6.2} | {:6.2} |",
        q(0.5),
        q(0.99),
        times_ms[frames - 1]
    );
    println!(
        "BENCH track_frame p50_ms={:.3} p99_ms={:.3} max_ms={:.3}",
        q(0.5),
        q(0.99),
        times_ms[frames - 1]
    );
}
