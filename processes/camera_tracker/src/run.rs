//! The tracker's frame loops: each source's frames, as they come, through the
//! [`FrameObserver`] and out as observations. The tracker runs at the camera's rate on
//! frames (the zero-copy frame service, a device or a file), not per control tick on
//! topics, so it has loops of its own rather than the tick driver's.

use std::process::ExitCode;
use std::time::{Duration, Instant};

#[cfg(not(feature = "v4l2"))]
use anyhow::bail;
use anyhow::Context;
use runtime::{
    FramePublisher, FrameSubscriber, HealthReporter, LoopStats, ProcessContext, Publisher,
};
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::{FrameHeader, PayloadObservation, PixelFormat, ProcessState, MAX_FRAME_BYTES};
use vision::{FrameSource, RawReplay, VideoFrame, Y4mReplay};

use crate::config::{SourceConfig, TrackerProcessConfig, V4l2Source};
use crate::observer::{Frame, FrameObserver};

struct Output {
    observer: FrameObserver,
    /// The frames of a device or file, shared on the frame service for the logger's images
    /// (`None` when the frames come from that service already).
    frames_out: Option<FramePublisher>,
    observations: Publisher<PayloadObservation>,
    health: HealthReporter,
    stats: LoopStats,
    bad_frames: u64,
    period_ns: u64,
}

impl Output {
    /// Shares a device's or file's frame on the frame service, observes it and publishes
    /// the observation.
    fn frame(&mut self, frame: &Frame<'_>) -> anyhow::Result<()> {
        let started = Instant::now();
        if let Some(frames) = self
            .frames_out
            .as_mut()
            .filter(|_| frame.rgb.len() <= MAX_FRAME_BYTES)
        {
            let mut h = FrameHeader {
                frame_seq: frame.seq,
                width_px: frame.width as u32,
                height_px: frame.height as u32,
                format: PixelFormat::Rgb8.to_wire(),
                ..FrameHeader::default()
            };
            h.header.stamp_ns = frame.stamp_ns;
            h.header.step = frame.stamp_ns / self.period_ns;
            frames.send(h, frame.rgb)?;
        }
        let o = self.observer.observe(frame);
        self.observations.send(o)?;
        self.stats.record(started.elapsed());
        self.health
            .maybe_report(&mut self.stats, ProcessState::Running, o.header.step)?;
        Ok(())
    }
}

/// Runs until the source ends or shutdown.
pub fn run(cfg: &TrackerProcessConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (bus, shutdown) = (&ctx.bus, &ctx.shutdown);
    let period_ns = ctx.clock.period_ns();
    let frames_out = match cfg.source {
        SourceConfig::Shm => None,
        _ => Some(FramePublisher::create(bus)?),
    };
    let mut out = Output {
        observer: FrameObserver::new(cfg.tracker, period_ns),
        frames_out,
        period_ns,
        observations: bus.publisher(PAYLOAD_OBSERVATION)?,
        health: HealthReporter::new(bus, "camera_tracker")?,
        stats: LoopStats::default(),
        bad_frames: 0,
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
                let tick = runtime::monotonic_ns() / period_ns;
                out.health
                    .maybe_report(&mut out.stats, ProcessState::Running, tick)?;
                while frames.receive(|h, pixels| {
                    let (w, hgt) = (h.width_px as usize, h.height_px as usize);
                    if PixelFormat::from_wire(h.format) != Some(PixelFormat::Rgb8)
                        || pixels.len() != w * hgt * 3
                    {
                        out.bad_frames += 1;
                        return;
                    }
                    let frame = Frame {
                        seq: h.frame_seq,
                        stamp_ns: h.header.stamp_ns,
                        width: w,
                        height: hgt,
                        rgb: pixels,
                    };
                    if let Err(e) = out.frame(&frame) {
                        failure = Some(e);
                    }
                })? {}
            }
            if let Some(e) = failure {
                return Err(e);
            }
        }
        #[cfg(feature = "v4l2")]
        SourceConfig::V4l2(V4l2Source {
            device,
            width,
            height,
        }) => {
            let src =
                vision::V4l2Camera::open(device, *width, *height).context("opening the camera")?;
            // A live camera: frames are tracked as they come, never paced.
            live(src, &mut out, shutdown)?;
        }
        #[cfg(not(feature = "v4l2"))]
        SourceConfig::V4l2(V4l2Source {
            device,
            width,
            height,
        }) => bail!(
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
    let c = out.observer.counters();
    println!(
        "camera_tracker: {} frames, {} stable, {} bad frames, {} repeated frames",
        c.frames, c.stable, out.bad_frames, c.repeated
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
        out.frame(&Frame {
            seq: frame.seq,
            stamp_ns: frame.stamp_ns,
            width: frame.width,
            height: frame.height,
            rgb: &frame.rgb,
        })?;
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
        out.frame(&Frame {
            seq: frame.seq,
            stamp_ns: due.max(now),
            width: frame.width,
            height: frame.height,
            rgb: &frame.rgb,
        })?;
    }
    Ok(())
}
