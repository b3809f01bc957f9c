//! The tracker's loop over one frame source.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use runtime::config::MissionFile;
use runtime::{FrameSubscriber, HealthReporter, LoopStats, ProcessContext, Publisher};
use serde::Deserialize;
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::{PayloadObservation, PixelFormat, ProcessState, TrackState};
use vision::{
    BlobTracker, FrameSource, RawReplay, RepeatedFrames, Tracked, TrackerConfig, VideoFrame,
    Y4mReplay,
};

/// Where frames come from.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum SourceConfig {
    /// Shared-memory frames (sim_world's "pixels" mode, or any producer on the bus).
    Shm,
    /// A YUV4MPEG2 file.
    Y4m {
        /// The file, relative to the mission file.
        path: PathBuf,
    },
    /// A V4L2 webcam, YUYV (needs the `v4l2` feature).
    V4l2 {
        /// The device.
        device: PathBuf,
        /// Frame width.
        #[serde(default = "d_width")]
        width: usize,
        /// Frame height.
        #[serde(default = "d_height")]
        height: usize,
    },
    /// Packed RGB8 frames with one capture time (ns) per line in `timestamps`.
    Raw {
        /// The frames, relative to the mission file.
        path: PathBuf,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// The timestamps file, relative to the mission file.
        timestamps: PathBuf,
    },
}

/// The `[camera_tracker]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerProcessConfig {
    /// The frame source.
    pub source: SourceConfig,
    /// Replays: 1 plays at the recorded rate, 0 as fast as frames are tracked.
    #[serde(default = "d_speed")]
    pub replay_speed: f64,
    /// HSV range, gating and minimum blob size.
    #[serde(default)]
    pub tracker: TrackerConfig,
}

fn d_speed() -> f64 {
    1.0
}
fn d_width() -> usize {
    640
}
fn d_height() -> usize {
    480
}

impl TrackerProcessConfig {
    /// Reads and checks `[camera_tracker]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut cfg: TrackerProcessConfig = mission.section("camera_tracker")?;
        match &mut cfg.source {
            SourceConfig::Shm | SourceConfig::V4l2 { .. } => {}
            SourceConfig::Y4m { path } => *path = mission.resolve(path),
            SourceConfig::Raw {
                path, timestamps, ..
            } => {
                *path = mission.resolve(path);
                *timestamps = mission.resolve(timestamps);
            }
        }
        if !(cfg.replay_speed.is_finite() && cfg.replay_speed >= 0.0) {
            bail!(mission.invalid("camera_tracker.replay_speed", "must be a number >= 0"));
        }
        let g = cfg.tracker.gate;
        if g.stable_frames == 0 || !(g.max_jump_px.is_finite() && g.max_jump_px > 0.0) {
            bail!(mission.invalid(
                "camera_tracker.tracker.gate",
                "stable_frames >= 1 and max_jump_px > 0 are required"
            ));
        }
        Ok(cfg)
    }
}

/// Counters printed at the end.
#[derive(Debug, Default)]
struct Counters {
    frames: u64,
    stable: u64,
    bad_frames: u64,
}

struct Output {
    tracker: BlobTracker,
    repeats: RepeatedFrames,
    observations: Publisher<PayloadObservation>,
    health: HealthReporter,
    stats: LoopStats,
    counters: Counters,
    period_ns: u64,
}

impl Output {
    /// Tracks one RGB8 frame and publishes its observation.
    fn frame(
        &mut self,
        seq: u64,
        stamp_ns: u64,
        w: usize,
        h: usize,
        rgb: &[u8],
    ) -> anyhow::Result<()> {
        let started = Instant::now();
        // A frozen camera's repeated image is no picture of now.
        let tracked = if self.repeats.is_repeat(rgb) {
            self.tracker.no_new_picture()
        } else {
            self.tracker.track(rgb, w, h)
        };
        let (track, blob) = match tracked {
            Tracked::None => (TrackState::None, None),
            Tracked::Acquiring {
                u_px,
                v_px,
                area_px,
            } => (TrackState::Acquiring, Some((u_px, v_px, area_px))),
            Tracked::Stable {
                u_px,
                v_px,
                area_px,
            } => (TrackState::Stable, Some((u_px, v_px, area_px))),
            Tracked::Held {
                u_px,
                v_px,
                area_px,
            } => (TrackState::Held, Some((u_px, v_px, area_px))),
        };
        let mut o = PayloadObservation {
            frame_seq: seq,
            frame_stamp_ns: stamp_ns,
            track_state: track.to_wire(),
            ..Default::default()
        };
        if let Some((u, v, a)) = blob {
            o.u_px = u as f32;
            o.v_px = v as f32;
            o.area_px = a as f32;
        }
        o.header.stamp_ns = stamp_ns;
        o.header.step = stamp_ns / self.period_ns;
        self.observations.send(o)?;
        self.counters.frames += 1;
        self.counters.stable += u64::from(track == TrackState::Stable);
        self.stats.record(started.elapsed());
        self.health
            .maybe_report(&mut self.stats, ProcessState::Running, o.header.step)?;
        Ok(())
    }
}

/// Runs until the source ends or shutdown.
pub fn run(cfg: &TrackerProcessConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (bus, shutdown) = (&ctx.bus, &ctx.shutdown);
    let mut out = Output {
        tracker: BlobTracker::new(cfg.tracker),
        repeats: RepeatedFrames::new(),
        observations: bus.publisher(PAYLOAD_OBSERVATION)?,
        health: HealthReporter::new(bus, "camera_tracker")?,
        stats: LoopStats::default(),
        counters: Counters::default(),
        period_ns: (ctx.clock.period_s * 1e9) as u64,
    };
    out.health
        .report(&mut out.stats, ProcessState::Running, 0)?;
    match &cfg.source {
        SourceConfig::Shm => {
            let frames = FrameSubscriber::create(bus)?;
            let mut failure = None;
            while !shutdown.requested() && failure.is_none() {
                frames.wait_wakeup(Duration::from_millis(50))?;
                // The heartbeat also while no frame comes (the watchdog listens for it), at
                // the tick of now.
                let tick = runtime::monotonic_ns() / out.period_ns.max(1);
                out.health
                    .maybe_report(&mut out.stats, ProcessState::Running, tick)?;
                while frames.receive(|h, pixels| {
                    let (w, hgt) = (h.width_px as usize, h.height_px as usize);
                    if PixelFormat::from_wire(h.format) != Some(PixelFormat::Rgb8)
                        || pixels.len() != w * hgt * 3
                    {
                        out.counters.bad_frames += 1;
                        return;
                    }
                    if let Err(e) = out.frame(h.frame_seq, h.header.stamp_ns, w, hgt, pixels) {
                        failure = Some(e);
                    }
                })? {}
            }
            if let Some(e) = failure {
                return Err(e);
            }
        }
        #[cfg(feature = "v4l2")]
        SourceConfig::V4l2 {
            device,
            width,
            height,
        } => {
            let src =
                vision::V4l2Camera::open(device, *width, *height).context("opening the camera")?;
            // A live camera: frames are tracked as they come, never paced.
            live(src, &mut out, shutdown)?;
        }
        #[cfg(not(feature = "v4l2"))]
        SourceConfig::V4l2 {
            device,
            width,
            height,
        } => bail!(
            "camera_tracker.source: {} at {width}×{height} needs V4L2 support; build with \
             `cargo build --release -p camera_tracker --features v4l2`",
            device.display()
        ),
        SourceConfig::Y4m { path } => {
            let src = Y4mReplay::open(path).context("opening the replay")?;
            replay(src, cfg.replay_speed, &mut out, shutdown)?;
        }
        SourceConfig::Raw {
            path,
            width,
            height,
            timestamps,
        } => {
            let src =
                RawReplay::open(path, *width, *height, timestamps).context("opening the replay")?;
            replay(src, cfg.replay_speed, &mut out, shutdown)?;
        }
    }
    let _ = out.health.report(&mut out.stats, ProcessState::Stopping, 0);
    let c = &out.counters;
    println!(
        "camera_tracker: {} frames, {} stable, {} bad frames, {} repeated frames",
        c.frames,
        c.stable,
        c.bad_frames,
        out.repeats.repeats()
    );
    runtime::linger();
    Ok(ExitCode::SUCCESS)
}

/// Tracks a live source's frames as they arrive, stamped with their capture time.
#[cfg(feature = "v4l2")]
fn live(
    mut src: impl FrameSource,
    out: &mut Output,
    shutdown: &runtime::Shutdown,
) -> anyhow::Result<()> {
    let mut frame = VideoFrame::default();
    while !shutdown.requested() && src.next_frame(&mut frame)? {
        out.frame(
            frame.seq,
            frame.stamp_ns,
            frame.width,
            frame.height,
            &frame.rgb,
        )?;
    }
    Ok(())
}

/// Plays a recorded source: frames are stamped on the monotonic clock as they are
/// replayed (the recorded spacing kept at `speed` 1).
fn replay(
    mut src: impl FrameSource,
    speed: f64,
    out: &mut Output,
    shutdown: &runtime::Shutdown,
) -> anyhow::Result<()> {
    let mut frame = VideoFrame::default();
    let start = runtime::monotonic_ns();
    let mut first: Option<u64> = None;
    while !shutdown.requested() && src.next_frame(&mut frame)? {
        let t0 = *first.get_or_insert(frame.stamp_ns);
        let offset = frame.stamp_ns.saturating_sub(t0);
        let due = if speed > 0.0 {
            start + (offset as f64 / speed) as u64
        } else {
            runtime::monotonic_ns()
        };
        let now = runtime::monotonic_ns();
        if due > now {
            std::thread::sleep(Duration::from_nanos(due - now));
        }
        out.frame(
            frame.seq,
            due.max(now),
            frame.width,
            frame.height,
            &frame.rgb,
        )?;
    }
    Ok(())
}
