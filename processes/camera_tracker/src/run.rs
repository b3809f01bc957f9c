//! The tracker's frame loops: each source's frames, as they come, through the
//! [`FrameObserver`] and out as observations. The tracker runs at the camera's rate on
//! frames (the zero-copy frame service, a device or a file), not per control tick on
//! topics, so it has loops of its own rather than the tick driver's.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use runtime::{
    FramePublisher, FrameSubscriber, HealthReporter, LoopStats, ProcessContext, Publisher,
};
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::{FrameHeader, PayloadObservation, PixelFormat, ProcessState, MAX_FRAME_BYTES};
use vision::{FrameSource, VideoFrame};

use crate::config::TrackerProcessConfig;
use crate::observer::{Frame, FrameObserver};
use crate::source::{open_source, OpenedSource};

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
    let source = open_source(&cfg.source)?;
    let frames_out = match source {
        OpenedSource::Shm => None,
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
    match source {
        OpenedSource::Shm => shared_frames(&mut out, ctx)?,
        OpenedSource::Live(mut src) => live(src.as_mut(), &mut out, shutdown)?,
        OpenedSource::Recording(mut src) => {
            replay(src.as_mut(), cfg.replay_speed, &mut out, shutdown)?;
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

/// Tracks the frame service's frames (the simulator's, or another producer's) as they come.
fn shared_frames(out: &mut Output, ctx: &ProcessContext) -> anyhow::Result<()> {
    let (bus, shutdown) = (&ctx.bus, &ctx.shutdown);
    let period_ns = ctx.clock.period_ns();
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
    Ok(())
}

/// Tracks a live source's frames as they arrive, stamped with their capture time.
fn live(
    src: &mut dyn FrameSource,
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
    src: &mut dyn FrameSource,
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
