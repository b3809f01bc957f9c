//! Reference paths in normalised image coordinates (u/640, v/480, area/(640·480)), as in
//! the method's experiments (DESIGN.md §1): hover, square, circle, figure-8, sine, a detour
//! around an obstacle, a moving target, and the pickup → carry → dropoff schedule.

use crate::model::history::IMAGE_PX;
pub use crate::planning::point::Point;

/// A blob area typical of the rig (≈ 160 px² of 640×480), the default target area.
pub const DEFAULT_AREA: f32 = 160.0 / (IMAGE_PX.0 * IMAGE_PX.1);

/// A named path.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// Name (recorded in `TaskEvent`s and logs).
    pub name: &'static str,
    /// Waypoints, in order.
    pub points: Vec<Point>,
    /// Whether the path repeats after its last point.
    pub closed: bool,
}

/// The paths a mission names (`hover`, `square`, `circle`, `figure8`, `sine`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// [`hover`] at the image's centre.
    Hover,
    /// [`square`], 14 points per side.
    Square,
    /// [`circle`], 50 points.
    Circle,
    /// [`figure8`], 80 points.
    Figure8,
    /// [`sine`], 60 points.
    Sine,
}

impl PathKind {
    /// The path at the blob area `area` (depth is held), with the experiments' point counts.
    pub fn path(self, area: f32) -> Path {
        match self {
            PathKind::Hover => hover([0.5, 0.5, area]),
            PathKind::Square => square(14, area),
            PathKind::Circle => circle(50, area),
            PathKind::Figure8 => figure8(80, area),
            PathKind::Sine => sine(60, area),
        }
    }
}

/// Stay at one point.
pub fn hover(at: Point) -> Path {
    Path {
        name: "hover",
        points: vec![at],
        closed: false,
    }
}

/// A square of side 0.5 centred in the image, `per_side` points per side (released: 14),
/// counter-clockwise from the top-left corner.
pub fn square(per_side: usize, area: f32) -> Path {
    let (lo, hi) = (0.25f32, 0.75f32);
    let corners = [[lo, lo], [lo, hi], [hi, hi], [hi, lo]];
    let n = per_side.max(1);
    let mut points = Vec::with_capacity(4 * n);
    for side in 0..4 {
        let (a, b) = (corners[side], corners[(side + 1) % 4]);
        for i in 0..n {
            let t = i as f32 / n as f32;
            points.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), area]);
        }
    }
    Path {
        name: "square",
        points,
        closed: true,
    }
}

/// A circle centred at (0.5, 0.35) of radius 0.25, `n` points (released: 50).
pub fn circle(n: usize, area: f32) -> Path {
    let n = n.max(1);
    let points = (0..n)
        .map(|i| {
            let t = std::f32::consts::TAU * i as f32 / n as f32;
            // v grows downwards in the image; radius 0.25 in both normalised axes.
            [0.5 + 0.25 * t.cos(), 0.35 + 0.25 * t.sin(), area]
        })
        .collect();
    Path {
        name: "circle",
        points,
        closed: true,
    }
}

/// Relative depth swing of the figure-8: the payload flies at (1 ± this) × the camera
/// distance, so the blob's area spans ×(1 + 0.355)⁻² … ×(1 − 0.355)⁻² = ×0.54 … ×2.40, the
/// released code's ×(0.55…2.4) (DESIGN.md §1b [R]).
pub const FIGURE8_DEPTH_SWING: f32 = 0.355;

/// The figure-8 as the released code flies it (DESIGN.md §1b [R]): in the horizontal
/// plane, side to side twice per lap (u = 0.5 + 0.3 sin 2θ) and toward/away from the camera
/// once (depth × (1 + 0.355 sin θ), so the area follows its inverse square), at constant
/// v = 0.5; `n` points (released: 80).
pub fn figure8(n: usize, area: f32) -> Path {
    let n = n.max(1);
    let points = (0..n)
        .map(|i| {
            let t = std::f32::consts::TAU * i as f32 / n as f32;
            let depth = 1.0 + FIGURE8_DEPTH_SWING * t.sin();
            [0.5 + 0.3 * (2.0 * t).sin(), 0.5, area / (depth * depth)]
        })
        .collect();
    Path {
        name: "figure8",
        points,
        closed: true,
    }
}

/// A horizontal sine: u from 0.2 to 0.8, v = 0.5 + 0.15 sin(2π u / 0.3), `n` points.
pub fn sine(n: usize, area: f32) -> Path {
    let n = n.max(2);
    let points = (0..n)
        .map(|i| {
            let u = 0.2 + 0.6 * i as f32 / (n - 1) as f32;
            [
                u,
                0.5 + 0.15 * (std::f32::consts::TAU * u / 0.3).sin(),
                area,
            ]
        })
        .collect();
    Path {
        name: "sine",
        points,
        closed: false,
    }
}

/// A path from the left of the image to the right that detours above a square obstacle in
/// the middle; returns the path and the obstacle's keep-out region (for the cost).
pub fn obstacle_detour(n: usize, area: f32) -> (Path, crate::planning::cost::KeepOut) {
    let keep_out = crate::planning::cost::KeepOut {
        u_min: 0.42,
        u_max: 0.58,
        v_min: 0.42,
        v_max: 0.58,
    };
    let n = n.max(3);
    let points = (0..n)
        .map(|i| {
            let u = 0.15 + 0.7 * i as f32 / (n - 1) as f32;
            // A smooth bump that clears the obstacle's top edge by 0.08 at its centre.
            let bump = (-((u - 0.5) / 0.12).powi(2)).exp();
            [u, 0.5 - 0.16 * bump, area]
        })
        .collect();
    (
        Path {
            name: "obstacle",
            points,
            closed: false,
        },
        keep_out,
    )
}

/// A target that moves by itself along a Lissajous figure, one position per tick for
/// `ticks` ticks: the follower's goals are where the target will be.
pub fn moving_target(ticks: usize, area: f32) -> Path {
    let n = ticks.max(1);
    let points = (0..n)
        .map(|k| {
            let t = k as f32 * 0.25;
            let tau = std::f32::consts::TAU;
            [
                0.5 + 0.25 * (tau * t / 20.0).sin(),
                0.45 + 0.15 * (tau * t / 13.0).sin(),
                area,
            ]
        })
        .collect();
    Path {
        name: "moving_target",
        points,
        closed: false,
    }
}

/// A change of the dynamics during a mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScheduleEvent {
    /// The payload is picked up (a string is now attached).
    Pickup,
    /// The payload is dropped off.
    Dropoff,
}

/// One stretch of a mission: a path flown for a number of ticks, with an event at its start.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// What happens as the segment starts.
    pub event: Option<ScheduleEvent>,
    /// The path of the segment.
    pub path: Path,
    /// Ticks spent on it.
    pub ticks: usize,
}

/// Pickup → carry → dropoff → fly again: hover without payload at the pickup point, pick it
/// up, carry it along `carry`, drop it off, fly `carry` again without it. Every event
/// changes the dynamics, so adaptation restarts there.
pub fn pickup_carry_dropoff(carry: Path, ticks_per_segment: usize, area: f32) -> Vec<Segment> {
    let first = carry.points.first().copied().unwrap_or([0.5, 0.5, area]);
    vec![
        Segment {
            event: None,
            path: hover(first),
            ticks: ticks_per_segment,
        },
        Segment {
            event: Some(ScheduleEvent::Pickup),
            path: carry.clone(),
            ticks: ticks_per_segment,
        },
        Segment {
            event: Some(ScheduleEvent::Dropoff),
            path: carry,
            ticks: ticks_per_segment,
        },
    ]
}

/// The segment index and the event (if any) at tick `k` of a schedule; `None` past its end.
pub fn schedule_at(segments: &[Segment], k: usize) -> Option<(usize, Option<ScheduleEvent>)> {
    let mut start = 0;
    for (i, s) in segments.iter().enumerate() {
        if k < start + s.ticks {
            return Some((i, if k == start { s.event } else { None }));
        }
        start += s.ticks;
    }
    None
}
