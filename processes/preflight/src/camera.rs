//! The camera's items: it opens and delivers frames at the configured rate (format and size
//! as negotiated), and the tracker holds a stable track of the payload for `track_s`. The
//! frames go through the tracker's own [`FrameObserver`] with the mission's HSV range.

use std::time::{Duration, Instant};

use camera_tracker::config::{SourceConfig, TrackerProcessConfig};
use camera_tracker::observer::{Frame, FrameObserver};
use camera_tracker::source::{open_source, OpenedSource};
use shared_types::{PixelFormat, TrackState};
use vision::VideoFrame;

use crate::checklist::Check;
use crate::preflight_config::PreflightConfig;

const CAMERA: &str = "camera delivers frames";
const TRACK: &str = "payload tracked, stable";

/// What the camera delivered while watched.
#[derive(Debug, Default)]
struct Watched {
    frames: u64,
    /// Capture times of the first and last frame (ns).
    span_ns: Option<(u64, u64)>,
    stable_frames: u64,
    /// The longest unbroken stable track (ns), and the one still running.
    longest_ns: u64,
    run_since_ns: Option<u64>,
    /// Frames of the wrong format or size.
    bad: u64,
}

impl Watched {
    fn take(&mut self, observer: &mut FrameObserver, frame: &Frame<'_>) {
        self.frames += 1;
        let t = frame.stamp_ns;
        self.span_ns = Some(self.span_ns.map_or((t, t), |(a, _)| (a, t)));
        let o = observer.observe(frame);
        if o.track() == Some(TrackState::Stable) {
            self.stable_frames += 1;
            let since = *self.run_since_ns.get_or_insert(t);
            self.longest_ns = self.longest_ns.max(t.saturating_sub(since));
        } else {
            self.run_since_ns = None;
        }
    }

    fn fps(&self) -> f64 {
        match self.span_ns {
            Some((a, b)) if b > a => (self.frames - 1) as f64 / ((b - a) as f64 * 1e-9),
            _ => 0.0,
        }
    }
}

/// The camera's two items. `bus`: where shared-memory frames come from (`source = shm`; a
/// node is opened on it only then).
pub fn check_camera(
    tracker: &TrackerProcessConfig,
    bus: &runtime::BusConfig,
    period_ns: u64,
    cfg: &PreflightConfig,
) -> Vec<Check> {
    let mut observer = FrameObserver::new(tracker.tracker, period_ns);
    let track_ns = (cfg.track_s * 1e9) as u64;
    let watched = match open_source(&tracker.source) {
        Err(e) => {
            return vec![
                Check::fail(CAMERA, format!("{e:#}")),
                Check::fail(TRACK, "not checked: no camera"),
            ]
        }
        Ok(OpenedSource::Shm) => {
            let watched = match runtime::Bus::open(bus, "preflight.camera") {
                Ok(node) => watch_shared(&node, &mut observer, track_ns, cfg),
                Err(e) => Err(format!(
                    "opening the bus {:?} for its frames: {e}",
                    bus.prefix
                )),
            };
            // Last on the bus (no simulator there), it closes the domain its node opened.
            let _ = runtime::close_domain(bus);
            watched
        }
        Ok(OpenedSource::Live(mut src) | OpenedSource::Recording(mut src)) => {
            watch_source(src.as_mut(), &mut observer, track_ns, cfg)
        }
    };
    let w = match watched {
        Ok(w) => w,
        Err(e) => {
            return vec![
                Check::fail(CAMERA, e),
                Check::fail(TRACK, "not checked: no camera"),
            ]
        }
    };
    vec![
        camera_verdict(&w, &tracker.source, cfg),
        track_verdict(&w, cfg),
    ]
}

/// Reads the frame service until a stable track of `track_ns` or `camera_s`.
fn watch_shared(
    bus: &runtime::Bus,
    observer: &mut FrameObserver,
    track_ns: u64,
    cfg: &PreflightConfig,
) -> Result<Watched, String> {
    let frames = runtime::FrameSubscriber::create(bus).map_err(|e| e.to_string())?;
    let mut w = Watched::default();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < cfg.camera_s && w.longest_ns < track_ns {
        frames
            .wait_wakeup(Duration::from_millis(50))
            .map_err(|e| e.to_string())?;
        while frames
            .receive(|h, pixels| {
                let (width, height) = (h.width_px as usize, h.height_px as usize);
                if PixelFormat::from_wire(h.format) != Some(PixelFormat::Rgb8)
                    || pixels.len() != width * height * 3
                {
                    w.bad += 1;
                    return;
                }
                let frame = Frame {
                    seq: h.frame_seq,
                    stamp_ns: h.header.stamp_ns,
                    width,
                    height,
                    rgb: pixels,
                };
                w.take(observer, &frame);
            })
            .map_err(|e| e.to_string())?
        {}
    }
    Ok(w)
}

/// Reads a camera or recording until a stable track of `track_ns` or `camera_s`.
fn watch_source(
    src: &mut dyn vision::FrameSource,
    observer: &mut FrameObserver,
    track_ns: u64,
    cfg: &PreflightConfig,
) -> Result<Watched, String> {
    let mut w = Watched::default();
    let mut frame = VideoFrame::default();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < cfg.camera_s && w.longest_ns < track_ns {
        match src.next_frame(&mut frame) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(format!("reading a frame: {e}")),
        }
        let f = Frame {
            seq: frame.seq,
            stamp_ns: frame.stamp_ns,
            width: frame.width,
            height: frame.height,
            rgb: &frame.rgb,
        };
        w.take(observer, &f);
    }
    Ok(w)
}

/// The configured frame rate, if the source has one.
fn configured_fps(source: &SourceConfig) -> Option<f64> {
    match source {
        SourceConfig::V4l2(v) => Some(v.fps),
        SourceConfig::Mjpeg { fps, .. } => Some(*fps),
        _ => None,
    }
}

fn camera_verdict(w: &Watched, source: &SourceConfig, cfg: &PreflightConfig) -> Check {
    let fps = w.fps();
    if w.frames < 2 {
        return Check::fail(
            CAMERA,
            format!(
                "{} frames in {:.1} s ({} of the wrong format or size){}",
                w.frames,
                cfg.camera_s,
                w.bad,
                if matches!(source, SourceConfig::Shm) {
                    ": nothing publishes frames on this bus prefix (is the simulator running, \
                     with --prefix as given here?)"
                } else {
                    ""
                }
            ),
        );
    }
    match configured_fps(source) {
        Some(want) if fps < cfg.min_fps_share * want => Check::fail(
            CAMERA,
            format!(
                "{fps:.1} fps, below {:.0} % of the configured {want} fps: too little light \
                 (auto exposure lengthens frames), or a busy USB bus",
                cfg.min_fps_share * 100.0
            ),
        ),
        want => Check::pass(
            CAMERA,
            format!(
                "{} frames at {fps:.1} fps{}",
                w.frames,
                want.map_or(String::new(), |f| format!(" (configured {f} fps)"))
            ),
        ),
    }
}

fn track_verdict(w: &Watched, cfg: &PreflightConfig) -> Check {
    let longest_s = w.longest_ns as f64 * 1e-9;
    if longest_s >= cfg.track_s {
        Check::pass(
            TRACK,
            format!(
                "a stable track for {longest_s:.1} s ({} of {} frames stable)",
                w.stable_frames, w.frames
            ),
        )
    } else {
        Check::fail(
            TRACK,
            format!(
                "the payload is not in view: its longest stable track was {longest_s:.1} s of \
                 the {:.1} s needed ({} of {} frames stable). Hang it in front of the camera; \
                 if it is there, set the HSV range (`camera_tracker calibrate`)",
                cfg.track_s, w.stable_frames, w.frames
            ),
        )
    }
}
