//! [`FoxgloveView`]: what the logger writes on the Foxglove channels besides the topics (see
//! [`flight_log::foxglove`]): camera images at the image rate, one set of annotations per
//! image (the payload, the targets, the predicted path), every process's log lines, the
//! payload as a point and the tracking error. Derived channels: their messages are not
//! counted as heard or lost (the topics they come from are).

use std::any::Any;
use std::collections::VecDeque;

use flight_log::foxglove::{
    self, Circle, Color, ImageAnnotations, Label, PointsAnnotation, PointsKind,
};
use flight_log::{ChannelId, LogError, LogWriter};
use shared_types::{
    FrameHeader, LatentEstimate, LogLine, PayloadObservation, PixelFormat, PlanDiagnostics,
    TrackState, Waypoints,
};

use crate::log_queue::LogQueue;

/// How camera frames are logged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageSampling {
    /// Images per second at most (0: none).
    pub rate_hz: f64,
    /// Width of a logged image at most: frames are shrunk by the smallest whole factor that
    /// fits.
    pub width_px: usize,
}

#[derive(Debug, Clone, Copy)]
struct Channels {
    point2: ChannelId,
    image: ChannelId,
    annotations: ChannelId,
    log: ChannelId,
    tracking_error: ChannelId,
}

/// A frame that went into the log, waiting for its observation to annotate it.
#[derive(Debug, Clone, Copy)]
struct LoggedFrame {
    seq: u64,
    /// The image's timestamp (wall clock).
    stamp_ns: u64,
    /// How much it was shrunk.
    factor: usize,
}

/// Logged frames whose observation may still come, and observations whose frame may still
/// come (each topic is drained in its own turn, in no fixed order): more than the frames a
/// subscriber buffers, so a frame and its observation always meet.
const AWAITING: usize = 2 * shared_types::FRAME_BUFFER;

/// Ticks of waypoints kept for their tracking error.
const UNSCORED: usize = 4;

/// The Foxglove channels' state: the latest of each input they are drawn from.
#[derive(Debug)]
pub struct FoxgloveView {
    channels: Channels,
    sampling: ImageSampling,
    /// CLOCK_REALTIME − CLOCK_MONOTONIC at the start: stamps (monotonic) to wall clock, the
    /// time Foxglove shows.
    wall_offset_ns: i128,
    next_image_ns: u64,
    logged: VecDeque<LoggedFrame>,
    observations: VecDeque<PayloadObservation>,
    waypoints: Option<Waypoints>,
    /// Waypoints whose tick's last observation may still come (the tracking error pairs
    /// them, as `analyze` does).
    unscored: VecDeque<Waypoints>,
    plan: Option<PlanDiagnostics>,
    latent: Option<LatentEstimate>,
    annotations: ImageAnnotations,
    images: u32,
}

impl FoxgloveView {
    /// Adds the Foxglove channels to `log` (the payload point on `point2_topic`).
    pub fn create(
        log: &mut LogWriter,
        point2_topic: &str,
        sampling: ImageSampling,
    ) -> Result<Self, LogError> {
        let channels = Channels {
            point2: log.add_point2_channel(point2_topic)?,
            image: log.add_foxglove_channel(&foxglove::IMAGE_CHANNEL)?,
            annotations: log.add_foxglove_channel(&foxglove::ANNOTATIONS_CHANNEL)?,
            log: log.add_foxglove_channel(&foxglove::LOG_CHANNEL)?,
            tracking_error: log.add_foxglove_channel(&foxglove::TRACKING_ERROR_CHANNEL)?,
        };
        Ok(Self {
            channels,
            sampling,
            wall_offset_ns: i128::from(runtime::realtime_ns())
                - i128::from(runtime::monotonic_ns()),
            next_image_ns: 0,
            logged: VecDeque::with_capacity(AWAITING),
            observations: VecDeque::with_capacity(AWAITING),
            waypoints: None,
            unscored: VecDeque::with_capacity(UNSCORED),
            plan: None,
            latent: None,
            annotations: ImageAnnotations::default(),
            images: 0,
        })
    }

    fn wall(&self, stamp_ns: u64) -> u64 {
        u64::try_from((i128::from(stamp_ns) + self.wall_offset_ns).max(0)).unwrap_or(0)
    }

    /// Takes what the Foxglove channels need from a topic's message, received at `now_ns`
    /// (wall clock).
    pub fn message(&mut self, msg: &dyn Any, queue: &mut LogQueue, now_ns: u64) {
        if let Some(o) = msg.downcast_ref::<PayloadObservation>() {
            self.observation(o, queue, now_ns);
        } else if let Some(w) = msg.downcast_ref::<Waypoints>() {
            self.waypoints = Some(*w);
            if self.unscored.len() == UNSCORED {
                self.unscored.pop_front();
            }
            self.unscored.push_back(*w);
            self.score(queue, now_ns);
        } else if let Some(p) = msg.downcast_ref::<PlanDiagnostics>() {
            self.plan = Some(*p);
        } else if let Some(l) = msg.downcast_ref::<LatentEstimate>() {
            self.latent = Some(*l);
        } else if let Some(line) = msg.downcast_ref::<LogLine>() {
            let h = line.header;
            queue.rendered(
                self.channels.log,
                (h.seq as u32, now_ns, h.stamp_ns),
                |out| foxglove::log_json(line, out),
            );
        }
    }

    fn observation(&mut self, o: &PayloadObservation, queue: &mut LogQueue, now_ns: u64) {
        let h = o.header;
        queue.rendered(
            self.channels.point2,
            (h.seq as u32, now_ns, h.stamp_ns),
            |out| foxglove::point2_json(o.u_px, o.v_px, out),
        );
        if self.observations.len() == AWAITING {
            self.observations.pop_front();
        }
        self.observations.push_back(*o);
        self.score(queue, now_ns);
        if let Some(i) = self.logged.iter().position(|f| f.seq == o.frame_seq) {
            let frame = self.logged[i];
            self.logged.drain(..=i);
            self.annotate(frame, o, queue, now_ns);
        }
    }

    /// The tracking error of each tick whose observations are complete (one of a later tick
    /// has come): its waypoints against its last observation, the pairing `analyze` scores,
    /// so that a lockstep flight's channel is the same on every run whatever order the
    /// topics were drained in.
    fn score(&mut self, queue: &mut LogQueue, now_ns: u64) {
        let Some(latest) = self.observations.back().map(|o| o.header.step) else {
            return;
        };
        while let Some(&w) = self.unscored.front() {
            let step = w.header.step;
            if latest <= step {
                break;
            }
            self.unscored.pop_front();
            let last = self
                .observations
                .iter()
                .rev()
                .find(|o| o.header.step == step);
            let Some((o, e)) = last.and_then(|o| Some((o, w.tracking_error_px(o)?))) else {
                continue;
            };
            let stamp = self.wall(o.frame_stamp_ns);
            queue.rendered(
                self.channels.tracking_error,
                (w.header.seq as u32, now_ns, w.header.stamp_ns),
                |out| foxglove::tracking_error_json(stamp, step, e, out),
            );
        }
    }

    /// Logs the frame if the image rate is due, and annotates it at once if its
    /// observation came first.
    pub fn frame(&mut self, h: &FrameHeader, pixels: &[u8], queue: &mut LogQueue, now_ns: u64) {
        let s = self.sampling;
        let (w, hgt) = (h.width_px as usize, h.height_px as usize);
        let stamp = h.header.stamp_ns;
        if s.rate_hz <= 0.0
            || PixelFormat::from_wire(h.format) != Some(PixelFormat::Rgb8)
            || pixels.len() != w * hgt * 3
            || stamp < self.next_image_ns
        {
            return;
        }
        let period_ns = (1e9 / s.rate_hz) as u64;
        // A sixth of the period early still counts (half a frame of 30 fps at 10 Hz), so
        // jitter in the frames' stamps does not skip one: 30 fps at 10 Hz keeps every third.
        self.next_image_ns = stamp.saturating_add(period_ns.saturating_sub(period_ns / 6));
        let factor = w.div_ceil(s.width_px.max(1)).max(1);
        let wall = self.wall(stamp);
        let seq = self.images;
        let logged = queue.image(self.channels.image, (seq, now_ns, stamp, wall), |rgb| {
            foxglove::downscale_rgb(pixels, (w, hgt), factor, rgb)
        });
        if !logged {
            return;
        }
        self.images = self.images.wrapping_add(1);
        let frame = LoggedFrame {
            seq: h.frame_seq,
            stamp_ns: wall,
            factor,
        };
        match self
            .observations
            .iter()
            .rev()
            .find(|o| o.frame_seq == h.frame_seq)
        {
            Some(&o) => self.annotate(frame, &o, queue, now_ns),
            None => {
                if self.logged.len() == AWAITING {
                    self.logged.pop_front();
                }
                self.logged.push_back(frame);
            }
        }
    }

    /// Writes the annotations of `frame`: what the pipeline knew when its observation came.
    fn annotate(
        &mut self,
        frame: LoggedFrame,
        o: &PayloadObservation,
        queue: &mut LogQueue,
        now_ns: u64,
    ) {
        let scale = 1.0 / frame.factor as f32;
        let a = &mut self.annotations;
        a.clear();
        payload(a, o, scale);
        if let Some(w) = &self.waypoints {
            targets(a, w, scale);
        }
        if let Some(p) = &self.plan {
            predicted_path(a, p, scale);
        }
        a.labels.push(status_label(o, self.latent.as_ref()));
        let (annotations, stamp) = (&self.annotations, frame.stamp_ns);
        queue.rendered(
            self.channels.annotations,
            (o.header.seq as u32, now_ns, o.header.stamp_ns),
            |out| annotations.write_json(stamp, out),
        );
    }
}

const STABLE: Color = Color::rgba(0.1, 0.9, 0.2, 1.0);
const HELD: Color = Color::rgba(1.0, 0.85, 0.0, 1.0);
const ACQUIRING: Color = Color::rgba(1.0, 0.5, 0.0, 1.0);
const TARGET: Color = Color::rgba(1.0, 0.2, 0.9, 1.0);
const PREDICTED: Color = Color::rgba(0.0, 0.85, 1.0, 1.0);
const LABEL: Color = Color::rgba(1.0, 1.0, 1.0, 1.0);
const LABEL_BACKGROUND: Color = Color::rgba(0.0, 0.0, 0.0, 0.6);

/// The payload as tracked: a circle of the blob's size, coloured by the track state.
fn payload(a: &mut ImageAnnotations, o: &PayloadObservation, scale: f32) {
    let color = match o.track() {
        Some(TrackState::Stable) => STABLE,
        Some(TrackState::Held) => HELD,
        Some(TrackState::Acquiring) => ACQUIRING,
        Some(TrackState::None) | None => return,
    };
    let diameter = 2.0 * (o.area_px.max(0.0) / std::f32::consts::PI).sqrt();
    a.circles.push(Circle {
        center_px: (o.u_px * scale, o.v_px * scale),
        diameter_px: (diameter * scale).max(6.0),
        thickness_px: 2.0,
        fill: Color::NONE,
        outline: color,
    });
}

/// The current waypoint as a ring, the next ones as dots.
fn targets(a: &mut ImageAnnotations, w: &Waypoints, scale: f32) {
    let n = usize::from(w.count).min(w.u_px.len());
    if n == 0 {
        return;
    }
    a.circles.push(Circle {
        center_px: (w.u_px[0] * scale, w.v_px[0] * scale),
        diameter_px: 12.0,
        thickness_px: 2.0,
        fill: Color::NONE,
        outline: TARGET,
    });
    a.points.push(PointsAnnotation {
        kind: PointsKind::Points,
        points_px: (1..n)
            .map(|i| (w.u_px[i] * scale, w.v_px[i] * scale))
            .collect(),
        color: TARGET,
        fill: Color::NONE,
        thickness_px: 4.0,
    });
}

/// The planner's predicted payload path of its chosen actions.
fn predicted_path(a: &mut ImageAnnotations, p: &PlanDiagnostics, scale: f32) {
    let n = usize::from(p.path_len).min(p.path_u_px.len());
    if n < 2 {
        return;
    }
    a.points.push(PointsAnnotation {
        kind: PointsKind::LineStrip,
        points_px: (0..n)
            .map(|i| (p.path_u_px[i] * scale, p.path_v_px[i] * scale))
            .collect(),
        color: PREDICTED,
        fill: Color::NONE,
        thickness_px: 2.0,
    });
}

/// Top-left: the track state and the latent estimate.
fn status_label(o: &PayloadObservation, latent: Option<&LatentEstimate>) -> Label {
    let track = match o.track() {
        Some(TrackState::Stable) => "stable",
        Some(TrackState::Held) => "held",
        Some(TrackState::Acquiring) => "acquiring",
        Some(TrackState::None) | None => "no track",
    };
    let text = match latent.filter(|l| l.dims > 0) {
        Some(l) => format!("{track}   z = {:.2} ± {:.2}", l.mean[0], l.sigma[0]),
        None => track.to_owned(),
    };
    Label {
        position_px: (6.0, 18.0),
        text,
        font_size_px: 14.0,
        color: LABEL,
        background: LABEL_BACKGROUND,
    }
}
