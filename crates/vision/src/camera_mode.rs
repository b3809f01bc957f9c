//! Choosing a webcam's capture mode — pixel format, size and frame rate — from what the
//! camera offers, with an error that lists the offer when nothing fits. Pure: the V4L2
//! source enumerates the offer and applies the choice; this is tested without a camera.

use serde::Deserialize;

/// A pixel format the tracker decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelCoding {
    /// Packed 4:2:2 Y'CbCr, uncompressed (no decoding cost, no compression artefacts).
    Yuyv,
    /// Motion JPEG: each frame a JPEG image (what most USB webcams give at 640×480, 30 fps).
    Mjpeg,
}

impl PixelCoding {
    /// The V4L2 fourcc.
    pub const fn fourcc(self) -> u32 {
        match self {
            PixelCoding::Yuyv => u32::from_le_bytes(*b"YUYV"),
            PixelCoding::Mjpeg => u32::from_le_bytes(*b"MJPG"),
        }
    }

    /// The format of a fourcc, if the tracker decodes it.
    pub fn from_fourcc(fourcc: u32) -> Option<Self> {
        [PixelCoding::Yuyv, PixelCoding::Mjpeg]
            .into_iter()
            .find(|c| c.fourcc() == fourcc)
    }
}

/// The format a mission asks for (`camera_tracker.source.format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FormatChoice {
    /// YUYV if the camera gives the size and rate in it, else MJPEG.
    #[default]
    Auto,
    /// YUYV only.
    Yuyv,
    /// MJPEG only.
    Mjpeg,
}

impl FormatChoice {
    fn allows(self, c: PixelCoding) -> bool {
        match self {
            FormatChoice::Auto => true,
            FormatChoice::Yuyv => c == PixelCoding::Yuyv,
            FormatChoice::Mjpeg => c == PixelCoding::Mjpeg,
        }
    }
}

/// One format and size a camera offers, with its frame intervals.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OfferedMode {
    /// The V4L2 fourcc.
    pub fourcc: u32,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// Frame intervals, each (numerator, denominator) seconds per frame.
    pub intervals: Vec<(u32, u32)>,
}

/// The mode to capture in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChosenMode {
    /// The pixel format.
    pub coding: PixelCoding,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// The frame interval, (numerator, denominator) seconds.
    pub interval: (u32, u32),
}

impl ChosenMode {
    /// Frames per second.
    pub fn fps(&self) -> f64 {
        fps(self.interval)
    }
}

fn fps((num, den): (u32, u32)) -> f64 {
    if num == 0 {
        0.0
    } else {
        f64::from(den) / f64::from(num)
    }
}

/// A camera's rate counts as `want` within 1 % (29.97 for 30).
const FPS_TOLERANCE: f64 = 0.99;

/// The mode for `width × height` at `want_fps` frames a second or more: among the allowed
/// formats at that size, the slowest interval that reaches the rate; YUYV before MJPEG when
/// both do. The error says what was asked and lists every mode offered.
pub fn choose_mode(
    offer: &[OfferedMode],
    (width, height): (usize, usize),
    want_fps: f64,
    choice: FormatChoice,
) -> Result<ChosenMode, String> {
    let mut best: Option<ChosenMode> = None;
    for m in offer
        .iter()
        .filter(|m| (m.width, m.height) == (width, height))
    {
        let Some(coding) = PixelCoding::from_fourcc(m.fourcc).filter(|&c| choice.allows(c)) else {
            continue;
        };
        let Some(&interval) = m
            .intervals
            .iter()
            .filter(|&&i| fps(i) >= want_fps * FPS_TOLERANCE)
            .min_by(|&&a, &&b| fps(a).total_cmp(&fps(b)))
        else {
            continue;
        };
        let mode = ChosenMode {
            coding,
            width,
            height,
            interval,
        };
        // YUYV is listed before MJPEG in `PixelCoding`: the first found of it wins.
        if best.is_none_or(|b| b.coding == PixelCoding::Mjpeg && coding == PixelCoding::Yuyv) {
            best = Some(mode);
        }
    }
    best.ok_or_else(|| {
        let wanted = match choice {
            FormatChoice::Auto => "YUYV or MJPEG",
            FormatChoice::Yuyv => "YUYV",
            FormatChoice::Mjpeg => "MJPEG",
        };
        format!(
            "the camera gives no {wanted} at {width}×{height} and {want_fps} fps; it offers: {}",
            describe(offer)
        )
    })
}

/// `YUYV 640×480 at 30, 15 fps; MJPG 1280×720 at 30 fps; …`
pub fn describe(offer: &[OfferedMode]) -> String {
    if offer.is_empty() {
        return "nothing (no format enumerated)".into();
    }
    offer
        .iter()
        .map(|m| {
            let rates: Vec<String> = m
                .intervals
                .iter()
                .map(|&i| format!("{}", (fps(i) * 100.0).round() / 100.0))
                .collect();
            format!(
                "{} {}×{} at {} fps",
                String::from_utf8_lossy(&m.fourcc.to_le_bytes()),
                m.width,
                m.height,
                rates.join(", ")
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn mode(fourcc: &[u8; 4], (w, h): (usize, usize), rates: &[u32]) -> OfferedMode {
        OfferedMode {
            fourcc: u32::from_le_bytes(*fourcc),
            width: w,
            height: h,
            intervals: rates.iter().map(|&r| (1, r)).collect(),
        }
    }

    /// A typical USB webcam: YUYV at 640×480 only at 5 fps, MJPEG at 30.
    fn webcam() -> Vec<OfferedMode> {
        vec![
            mode(b"YUYV", (640, 480), &[5]),
            mode(b"YUYV", (320, 240), &[30, 15]),
            mode(b"MJPG", (640, 480), &[30, 15]),
            mode(b"MJPG", (1280, 720), &[30]),
            mode(b"H264", (640, 480), &[30]),
        ]
    }

    #[test]
    fn a_webcam_that_gives_640x480_at_30_fps_only_as_mjpeg_is_captured_as_mjpeg() {
        let m = choose_mode(&webcam(), (640, 480), 30.0, FormatChoice::Auto).unwrap();
        assert_eq!(m.coding, PixelCoding::Mjpeg);
        assert_eq!(m.fps(), 30.0);
    }

    #[test]
    fn yuyv_is_preferred_when_it_reaches_the_rate_and_the_slowest_sufficient_rate_is_taken() {
        let m = choose_mode(&webcam(), (320, 240), 10.0, FormatChoice::Auto).unwrap();
        assert_eq!((m.coding, m.fps()), (PixelCoding::Yuyv, 15.0));
        let m = choose_mode(&webcam(), (640, 480), 5.0, FormatChoice::Auto).unwrap();
        assert_eq!((m.coding, m.fps()), (PixelCoding::Yuyv, 5.0));
        // 29.97 counts as 30.
        let ntsc = [OfferedMode {
            intervals: vec![(1001, 30000)],
            ..mode(b"YUYV", (640, 480), &[])
        }];
        assert!(choose_mode(&ntsc, (640, 480), 30.0, FormatChoice::Auto).is_ok());
    }

    #[test]
    fn nothing_that_fits_is_an_error_listing_what_the_camera_offers() {
        let e = choose_mode(&webcam(), (640, 480), 30.0, FormatChoice::Yuyv).unwrap_err();
        assert!(e.contains("no YUYV at 640×480 and 30 fps"), "{e}");
        assert!(e.contains("YUYV 640×480 at 5 fps"), "{e}");
        assert!(e.contains("MJPG 640×480 at 30, 15 fps"), "{e}");
        assert!(e.contains("H264"), "{e}");
        let e = choose_mode(&webcam(), (800, 600), 30.0, FormatChoice::Auto).unwrap_err();
        assert!(e.contains("no YUYV or MJPEG at 800×600"), "{e}");
        let e = choose_mode(&[], (640, 480), 30.0, FormatChoice::Auto).unwrap_err();
        assert!(e.contains("nothing"), "{e}");
    }
}
