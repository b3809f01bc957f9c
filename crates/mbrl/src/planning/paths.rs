//! Reference paths in normalised image coordinates (u/640, v/480, area/(640·480)), as in
//! the method's experiments (DESIGN.md §1): hover, square, circle, figure-8, sine.

/// A normalised observation or target: (u, v, area).
pub type Point = [f32; 3];

/// A blob area typical of the rig (≈ 160 px² of 640×480), the default target area.
pub const DEFAULT_AREA: f32 = 160.0 / (640.0 * 480.0);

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

/// A figure-8 of amplitude 0.3 with the area modulated by ±35 %, `n` points (released: 80).
pub fn figure8(n: usize, area: f32) -> Path {
    let n = n.max(1);
    let points = (0..n)
        .map(|i| {
            let t = std::f32::consts::TAU * i as f32 / n as f32;
            [
                0.5 + 0.3 * t.sin(),
                0.5 + 0.15 * (2.0 * t).sin(),
                area * (1.0 + 0.35 * t.sin()),
            ]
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
