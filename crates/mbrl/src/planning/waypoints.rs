//! [`WaypointFollower`]: the method's waypoint logic — wait until the first waypoint is
//! reached within a tolerance, then advance one waypoint per tick in which the payload is
//! seen; the planner's goals are the current waypoint and the next H. A blind tick (the
//! planner hovers) stops the path's clock, so that after an outage the path resumes where
//! the payload was left, not seconds ahead of it.

use crate::planning::paths::{Path, Point};

/// Where the payload is on its path.
#[derive(Debug, Clone)]
pub struct WaypointFollower {
    path: Path,
    tolerance: f32,
    index: usize,
    started: bool,
}

impl WaypointFollower {
    /// Follows `path`; the first waypoint counts as reached within `tolerance` (normalised
    /// image units, on u and v).
    pub fn new(path: Path, tolerance: f32) -> Self {
        Self {
            path,
            tolerance,
            index: 0,
            started: false,
        }
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the first waypoint has been reached (tracking error counts from then).
    pub fn started(&self) -> bool {
        self.started
    }

    /// Index of the current waypoint.
    pub fn index(&self) -> usize {
        self.index
    }

    /// Whether an open path has been flown to its end.
    pub fn finished(&self) -> bool {
        self.started && !self.path.closed && self.index + 1 >= self.path.points.len()
    }

    fn point(&self, i: usize) -> Point {
        let n = self.path.points.len();
        if self.path.closed {
            self.path.points[i % n]
        } else {
            self.path.points[i.min(n - 1)]
        }
    }

    /// Moves on one tick given the latest observation (`None`: not tracked — the path
    /// holds, before the start and after it).
    pub fn tick(&mut self, observed: Option<Point>) {
        let Some(o) = observed else {
            return;
        };
        if self.started {
            self.index += 1;
        } else {
            let first = self.point(0);
            let d = ((o[0] - first[0]).powi(2) + (o[1] - first[1]).powi(2)).sqrt();
            self.started = d <= self.tolerance;
        }
    }

    /// Joins the path at the waypoint nearest `observed` (u, v), as started: a planner
    /// restarted while the drone flies the path carries on from where the payload is rather
    /// than flying it back to the path's first waypoint.
    pub fn rejoin(&mut self, observed: Point) {
        let d = |p: &Point| (p[0] - observed[0]).powi(2) + (p[1] - observed[1]).powi(2);
        self.index = (0..self.path.points.len())
            .min_by(|&a, &b| d(&self.path.points[a]).total_cmp(&d(&self.path.points[b])))
            .unwrap_or(0);
        self.started = true;
    }

    /// The current waypoint and the next `horizon`, written into `goals` (`horizon + 1`).
    pub fn goals(&self, goals: &mut [Point]) {
        for (k, g) in goals.iter_mut().enumerate() {
            *g = if self.started {
                self.point(self.index + k)
            } else {
                self.point(0)
            };
        }
    }
}
