//! The camera tracker on arbitrary frames: the first two bytes give the size (up to 64×48),
//! the rest the pixels (a short buffer is a frame of the wrong size). A detection lies inside
//! the image.
#![no_main]

use libfuzzer_sys::fuzz_target;
use vision::{BlobTracker, RepeatedFrames, TrackerConfig};

fuzz_target!(|data: &[u8]| {
    let [w, h, pixels @ ..] = data else { return };
    let (w, h) = (usize::from(*w % 65), usize::from(*h % 49));
    let mut tracker = BlobTracker::new(TrackerConfig::default());
    let mut repeats = RepeatedFrames::new();
    // Twice: the second frame is a repeat, gated as no picture.
    for _ in 0..2 {
        if let Some(d) = tracker.detect(pixels, w, h) {
            assert!(d.area_px >= 1.0 && d.area_px <= (w * h) as f64);
            assert!((0.0..=w as f64).contains(&d.u_px) && (0.0..=h as f64).contains(&d.v_px));
        }
        if repeats.is_repeat(pixels) {
            let _ = tracker.no_new_picture();
        } else {
            let _ = tracker.track(pixels, w, h);
        }
    }
});
