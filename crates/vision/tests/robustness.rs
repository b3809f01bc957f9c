//! The tracker on arbitrary frames (random sizes, random and mutated pixels): a detection
//! inside the image or none, never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vision::{BlobTracker, TrackerConfig};

#[test]
fn arbitrary_frames_give_a_blob_inside_the_image_or_none() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut tracker = BlobTracker::new(TrackerConfig::default());
    let mut found = 0;
    for i in 0..400 {
        let (w, h) = (rng.random_range(0..80usize), rng.random_range(0..60usize));
        // Sometimes the buffer does not match the claimed size.
        let n = if i % 7 == 0 {
            rng.random_range(0..w * h * 3 + 5)
        } else {
            w * h * 3
        };
        let mut rgb: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        // Half the frames get orange squares of random size.
        if i % 2 == 0 && n == w * h * 3 && w > 4 && h > 4 {
            let (x0, y0, s) = (rng.random_range(0..w - 3), rng.random_range(0..h - 3), 3);
            for y in y0..(y0 + s * 2).min(h) {
                for x in x0..(x0 + s * 2).min(w) {
                    rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[235, 110, 30]);
                }
            }
        }
        if let Some(d) = tracker.detect(&rgb, w, h) {
            found += 1;
            assert!(d.area_px >= 1.0 && d.area_px <= (w * h) as f64);
            assert!((0.0..=w as f64).contains(&d.u_px) && (0.0..=h as f64).contains(&d.v_px));
        }
        let _ = tracker.track(&rgb, w, h);
    }
    assert!(found > 50, "{found} frames with a blob");
}
