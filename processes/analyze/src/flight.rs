//! [`Flight`]: the time series of one flight log, and [`FlightSummary`], its figures.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use anyhow::Context;
use shared_types::topics::{
    HEALTH, LATENT_ESTIMATE, PAYLOAD_OBSERVATION, PLAN_DIAGNOSTICS, SIM_GROUND_TRUTH, TASK_EVENT,
    VELOCITY_COMMAND, WAYPOINTS,
};
use shared_types::{
    Health, LatentEstimate, PayloadObservation, PlanDiagnostics, SimGroundTruth, TaskEvent,
    TaskEventKind, VelocityCommand, Waypoints, WireMessage, CONTROL_PERIOD_NS, MAX_LATENT_DIMS,
};

/// Distance from the truth, in every dimension, within which the latent estimate counts as
/// converged.
pub const LATENT_TOLERANCE: f32 = 0.25;
/// A latent value, the first [`LatentPoint::dims`] entries used.
pub type Latent = [f32; MAX_LATENT_DIMS];
/// Path segments the tracking error is reported for (quarters of the waypoints).
pub const SEGMENTS: usize = 4;
/// Image size of the error metric.
const IMAGE_PX: (f32, f32) = shared_types::IMAGE_SIZE_PX;

/// One control tick as flown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Tick number.
    pub step: u64,
    /// Seconds since the first tick.
    pub t_s: f64,
    /// The observation the tick's command was planned from (the tick's own in lockstep).
    pub obs: Option<PayloadObservation>,
    /// The waypoints of the tick.
    pub goal: Option<Waypoints>,
}

/// One latent estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatentPoint {
    /// The tick whose transitions it includes.
    pub step: u64,
    /// Seconds since the first estimate.
    pub t_s: f64,
    /// Dimensions in use (those of the estimate, and of the truth if it has fewer).
    pub dims: usize,
    /// Posterior mean per dimension.
    pub mean: Latent,
    /// Posterior standard deviation per dimension.
    pub sigma: Latent,
    /// The true latent then, if the simulator logged it.
    pub truth: Option<Latent>,
    /// Task epoch (changes at a pickup or dropoff).
    pub epoch: u32,
}

/// The dimensions a convergence figure looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dims {
    /// Every dimension in use: converged when each is within tolerance.
    All,
    /// One dimension.
    One(usize),
}

impl LatentPoint {
    /// Whether the estimate is within [`LATENT_TOLERANCE`] of `truth` in `dims`.
    fn within(&self, truth: &Latent, dims: Dims) -> bool {
        let range = match dims {
            Dims::All => 0..self.dims,
            Dims::One(d) => d..d + 1,
        };
        range
            .into_iter()
            .all(|d| (self.mean[d] - truth[d]).abs() <= LATENT_TOLERANCE)
    }
}

/// Everything the figures and plots are computed from.
#[derive(Debug, Clone, Default)]
pub struct Flight {
    /// Control ticks in order.
    pub ticks: Vec<Tick>,
    /// Latent estimates in order.
    pub latents: Vec<LatentPoint>,
    /// Plan times in ms.
    pub plan_ms: Vec<f64>,
    /// Plans the time budget cut short (fewer iterations than configured).
    pub plans_cut_short: usize,
    /// The last missed-deadline count each process reported.
    pub missed_by_process: BTreeMap<String, u64>,
    /// Ticks at which the true payload was outside the image.
    pub out_of_frame: usize,
    /// Ticks at which the task changed (a pickup, a dropoff: each a `TaskEvent` that
    /// flushes adaptation), in order.
    pub task_changes: Vec<u64>,
    /// Each tick's command (vx, vy, vz).
    pub commands: BTreeMap<u64, [f32; 3]>,
    /// Whether the log is a what-if log (it holds `whatif/` channels, `replay --out`).
    pub whatif: bool,
}

/// Which run of a what-if log to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// The recorded flight (every log has it).
    Recorded,
    /// The replay: the recorded inputs, the replayed estimates, commands, waypoints and
    /// diagnostics (open loop: its commands were not flown).
    WhatIf,
}

/// The topic a message of channel `channel` counts as in `view` (`None`: not part of it).
fn seen_as(channel: &str, view: View) -> Option<&str> {
    match (channel.strip_prefix(flight_log::WHATIF_PREFIX), view) {
        (Some(topic), View::WhatIf) => Some(topic),
        (Some(_), View::Recorded) => None,
        (None, View::WhatIf) if flight_log::WHATIF_TOPICS.contains(&channel) => None,
        (None, _) => Some(channel),
    }
}

fn decode<T: WireMessage>(data: &[u8], path: &Path) -> anyhow::Result<T> {
    T::from_json(data)
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("{}: a {} message", path.display(), T::TYPE_NAME))
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

fn tracked(o: &PayloadObservation) -> bool {
    o.is_tracked()
}

impl Flight {
    /// Reads the flight from `path` (a what-if log's recorded flight).
    pub fn from_log(path: &Path) -> anyhow::Result<Self> {
        Self::from_log_view(path, View::Recorded)
    }

    /// Reads `view` of the flight in `path`.
    pub fn from_log_view(path: &Path, view: View) -> anyhow::Result<Self> {
        let mut reading = Reading::default();
        let mut error: Option<anyhow::Error> = None;
        flight_log::read_log(path, |m| {
            if error.is_some() {
                return;
            }
            reading.flight.whatif |= m.topic.starts_with(flight_log::WHATIF_PREFIX);
            if let Some(topic) = seen_as(m.topic, view) {
                if let Err(e) = reading.take(topic, m.data, path) {
                    error = Some(e);
                }
            }
        })?;
        match error {
            Some(e) => Err(e),
            None => Ok(reading.finish()),
        }
    }

    /// Mean pixel error of each lap of a closed path (a lap: the waypoint index from
    /// k·points to (k + 1)·points − 1), and how many laps were flown to their last waypoint.
    pub fn laps(&self) -> (Vec<Option<f64>>, usize) {
        let mut sums: Vec<(f64, usize)> = Vec::new();
        let mut completed = 0;
        for t in &self.ticks {
            let (Some(w), obs) = (t.goal, t.obs) else {
                continue;
            };
            if w.started != 1 || w.path_points == 0 {
                continue;
            }
            let points = w.path_points as usize;
            let lap = w.index as usize / points;
            completed = completed.max((w.index as usize + 1) / points);
            if sums.len() <= lap {
                sums.resize(lap + 1, (0.0, 0));
            }
            if let Some(e) = obs.and_then(|o| w.tracking_error_px(&o)) {
                sums[lap].0 += e;
                sums[lap].1 += 1;
            }
        }
        let means = sums
            .iter()
            .map(|&(s, n)| (n > 0).then(|| s / n as f64))
            .collect();
        (means, completed)
    }

    /// Pixel error of each tick on the path: (tick, segment, error).
    pub fn errors(&self) -> Vec<(u64, usize, f64)> {
        self.ticks
            .iter()
            .filter_map(|t| {
                let (o, w) = (t.obs?, t.goal?);
                let e = w.tracking_error_px(&o)?;
                let points = (w.path_points as usize).max(1);
                let seg = (w.index as usize * SEGMENTS / points).min(SEGMENTS - 1);
                Some((t.step, seg, e))
            })
            .collect()
    }
}

/// Why a flight counts as failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The first waypoint was never reached (tracking never started).
    NeverStarted,
    /// The path's last waypoint was never reached.
    NeverFinished,
    /// The payload left the camera's image.
    LeftFrame,
    /// The log holds no observation for any tick: nothing to score.
    NoObservations,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Failure::NeverStarted => "first waypoint never reached",
            Failure::NeverFinished => "last waypoint never reached",
            Failure::LeftFrame => "payload left the frame",
            Failure::NoObservations => "no observations logged",
        })
    }
}

/// Figures of one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightSummary {
    /// Control ticks.
    pub ticks: usize,
    /// Mean L2 distance in pixels between the payload and the current waypoint, over the
    /// tracked ticks after the first waypoint was reached (`None` if it never was).
    pub tracking_error_px: Option<f64>,
    /// The same per quarter of the path's waypoints.
    pub segment_error_px: [Option<f64>; SEGMENTS],
    /// The same per lap of a closed path (the last one possibly unfinished).
    pub lap_error_px: Vec<Option<f64>>,
    /// Laps flown to their last waypoint.
    pub laps_completed: usize,
    /// The same per task phase (the flight cut at each pickup and dropoff).
    pub phase_error_px: Vec<Option<f64>>,
    /// Ticks that count in the tracking error.
    pub tracked_on_path: usize,
    /// Ticks at which the payload was not tracked.
    pub untracked: usize,
    /// How close the tracked payload came to the image's edge, px (the least distance of its
    /// centre to any side, over the ticks; what the explorer's margin keeps).
    pub edge_margin_px: Option<f64>,
    /// What went wrong, if anything.
    pub failures: Vec<Failure>,
    /// The last latent estimate (with the true latent, if logged).
    pub latent_last: Option<LatentPoint>,
    /// Seconds from the first estimate (of the last task epoch) until the estimate stays
    /// within [`LATENT_TOLERANCE`] of the truth in every dimension.
    pub latent_converged_s: Option<f64>,
    /// Seconds from the same first estimate until the estimate first comes within
    /// [`LATENT_TOLERANCE`] of the truth in every dimension.
    pub latent_first_within_s: Option<f64>,
    /// Per task epoch (a pickup or dropoff starts one): epoch, its true latent, the last
    /// estimate in it, and the seconds from its first estimate to convergence.
    pub epochs: Vec<EpochFigures>,
    /// Largest missed-deadline count any process reported.
    pub missed_deadlines: u64,
    /// The missed deadlines each process reported last (those with any).
    pub missed_by_process: BTreeMap<String, u64>,
    /// Plan time p50 and p99 in ms.
    pub plan_ms: Option<(f64, f64)>,
    /// Plans in all, and those the time budget cut short.
    pub plans: (usize, usize),
}

/// The latent figures of one task epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochFigures {
    /// The epoch.
    pub epoch: u32,
    /// Its last estimate, with the truth then if logged.
    pub last: LatentPoint,
    /// Seconds from its first estimate to convergence in every dimension (`None`: not
    /// converged).
    pub converged_s: Option<f64>,
    /// The same per dimension (the first `last.dims` used).
    pub converged_dim_s: [Option<f64>; MAX_LATENT_DIMS],
    /// Its duration in seconds.
    pub duration_s: f64,
}

impl EpochFigures {
    /// The figures of `part`, one epoch's estimates (not empty).
    fn of(part: &[LatentPoint]) -> Option<Self> {
        let (first, last) = (part.first()?, *part.last()?);
        let mut converged_dim_s = [None; MAX_LATENT_DIMS];
        for (d, c) in converged_dim_s.iter_mut().enumerate().take(last.dims) {
            *c = convergence_s(part, Dims::One(d));
        }
        Some(Self {
            epoch: first.epoch,
            last,
            converged_s: convergence_s(part, Dims::All),
            converged_dim_s,
            duration_s: last.t_s - first.t_s,
        })
    }
}

/// The truth of each point of `points`, the last one's where a point has none.
fn truths(points: &[LatentPoint]) -> Option<impl Iterator<Item = (&LatentPoint, Latent)>> {
    let z = points.last()?.truth?;
    Some(points.iter().map(move |l| (l, l.truth.unwrap_or(z))))
}

/// Seconds from the start of `points` until the estimate first comes within tolerance in
/// `dims`.
pub fn first_within_s(points: &[LatentPoint], dims: Dims) -> Option<f64> {
    let first = points.first()?;
    truths(points)?
        .find(|(l, z)| l.within(z, dims))
        .map(|(l, _)| l.t_s - first.t_s)
}

/// Seconds from the start of `points` until the estimate stays within tolerance in `dims`.
pub fn convergence_s(points: &[LatentPoint], dims: Dims) -> Option<f64> {
    let first = points.first()?;
    let outside: Vec<bool> = truths(points)?.map(|(l, z)| !l.within(&z, dims)).collect();
    match outside.iter().rposition(|&o| o) {
        None => Some(0.0),
        Some(i) if i + 1 < points.len() => Some(points[i + 1].t_s - first.t_s),
        Some(_) => None,
    }
}

/// `v`'s first `dims` values as `a` or `(a, b, …)`, two decimals.
pub fn format_latent(v: &Latent, dims: usize) -> String {
    let each: Vec<String> = v[..dims].iter().map(|x| format!("{x:.2}")).collect();
    match each.len() {
        1 => each[0].clone(),
        _ => format!("({})", each.join(", ")),
    }
}

impl FlightSummary {
    /// The figures of `flight`.
    pub fn of(flight: &Flight) -> Self {
        let errors = flight.errors();
        let mean = |v: &mut dyn Iterator<Item = f64>| {
            let (n, s) = v.fold((0usize, 0.0), |(n, s), e| (n + 1, s + e));
            (n > 0).then(|| s / n as f64)
        };
        let mut segment_error_px = [None; SEGMENTS];
        for (i, seg) in segment_error_px.iter_mut().enumerate() {
            *seg = mean(&mut errors.iter().filter(|e| e.1 == i).map(|e| e.2));
        }
        let untracked = flight
            .ticks
            .iter()
            .filter(|t| !t.obs.is_some_and(|o| tracked(&o)))
            .count();
        let mut failures = Vec::new();
        if !flight.ticks.iter().any(|t| t.obs.is_some()) {
            failures.push(Failure::NoObservations);
        }
        let goals: Vec<&Waypoints> = flight
            .ticks
            .iter()
            .filter_map(|t| t.goal.as_ref())
            .collect();
        if goals.is_empty() {
            // No path was flown (an explorer's flight, or one flown by hand): nothing to fail.
        } else if !goals.iter().any(|w| w.started == 1) {
            failures.push(Failure::NeverStarted);
        } else if !goals
            .iter()
            .any(|w| w.path_points > 0 && w.index + 1 >= w.path_points)
        {
            failures.push(Failure::NeverFinished);
        }
        let left_frame = flight.out_of_frame > 0
            || flight.ticks.iter().any(|t| {
                t.obs.is_some_and(|o| {
                    tracked(&o)
                        && (!(0.0..IMAGE_PX.0).contains(&o.u_px)
                            || !(0.0..IMAGE_PX.1).contains(&o.v_px))
                })
            });
        if left_frame {
            failures.push(Failure::LeftFrame);
        }
        // Convergence counts within the last task epoch (a pickup or dropoff restarts it).
        let epoch = flight.latents.last().map_or(0, |l| l.epoch);
        let since = flight
            .latents
            .iter()
            .position(|l| l.epoch == epoch)
            .unwrap_or(0);
        let l = &flight.latents;
        let epochs = l
            .chunk_by(|a, b| a.epoch == b.epoch)
            .filter_map(EpochFigures::of)
            .collect();
        // Tracking per task phase: from each change's tick to the next's.
        let mut bounds = vec![0];
        bounds.extend(&flight.task_changes);
        let phase_error_px = bounds
            .iter()
            .enumerate()
            .map(|(i, &from)| {
                let to = bounds.get(i + 1).copied().unwrap_or(u64::MAX);
                mean(
                    &mut errors
                        .iter()
                        .filter(|e| (from..to).contains(&e.0))
                        .map(|e| e.2),
                )
            })
            .collect();
        let p = &flight.plan_ms;
        let (lap_error_px, laps_completed) = flight.laps();
        Self {
            ticks: flight.ticks.len(),
            tracking_error_px: mean(&mut errors.iter().map(|e| e.2)),
            segment_error_px,
            lap_error_px,
            laps_completed,
            phase_error_px,
            tracked_on_path: errors.len(),
            untracked,
            edge_margin_px: edge_margin_px(flight),
            failures,
            latent_last: flight.latents.last().copied(),
            latent_converged_s: convergence_s(&l[since..], Dims::All),
            latent_first_within_s: first_within_s(&l[since..], Dims::All),
            epochs,
            missed_deadlines: flight
                .missed_by_process
                .values()
                .copied()
                .max()
                .unwrap_or(0),
            missed_by_process: flight.missed_by_process.clone(),
            plan_ms: (!p.is_empty()).then(|| (percentile(p, 0.5), percentile(p, 0.99))),
            plans: (p.len(), flight.plans_cut_short),
        }
    }

    /// The figures as one JSON object (for scripts that aggregate many flights).
    pub fn to_json(&self, log: &Path) -> String {
        let num = |v: Option<f64>| v.map_or("null".to_owned(), |x| format!("{x:.4}"));
        let segs: Vec<String> = self.segment_error_px.iter().map(|s| num(*s)).collect();
        let laps: Vec<String> = self.lap_error_px.iter().map(|s| num(*s)).collect();
        let fails: Vec<String> = self.failures.iter().map(|f| format!("\"{f}\"")).collect();
        let epochs: Vec<String> = self.epochs.iter().map(EpochFigures::json).collect();
        let phases: Vec<String> = self.phase_error_px.iter().map(|s| num(*s)).collect();
        format!(
            "{{\"log\":{:?},\"ticks\":{},\"untracked\":{},\"tracking_error_px\":{},\"segment_error_px\":[{}],\"lap_error_px\":[{}],\"laps_completed\":{},\"phase_error_px\":[{}],\"edge_margin_px\":{},\"failures\":[{}],\"latent_final\":{},\"latent_truth\":{},\"latent_converged_s\":{},\"latent_first_within_s\":{},\"missed_deadlines\":{},\"plan_ms_p50\":{},\"plan_ms_p99\":{},\"plans\":{},\"plans_cut_short\":{},\"epochs\":[{}]}}",
            log.display().to_string(),
            self.ticks,
            self.untracked,
            num(self.tracking_error_px),
            segs.join(","),
            laps.join(","),
            self.laps_completed,
            phases.join(","),
            num(self.edge_margin_px),
            fails.join(","),
            num(self.latent_last.map(|l| f64::from(l.mean[0]))),
            num(self.latent_last.and_then(|l| l.truth).map(|z| f64::from(z[0]))),
            num(self.latent_converged_s),
            num(self.latent_first_within_s),
            self.missed_deadlines,
            num(self.plan_ms.map(|p| p.0)),
            num(self.plan_ms.map(|p| p.1)),
            self.plans.0,
            self.plans.1,
            epochs.join(","),
        )
    }
}

impl EpochFigures {
    /// The figures as one JSON object.
    fn json(&self) -> String {
        let num = |v: Option<f64>| v.map_or("null".to_owned(), |x| format!("{x:.4}"));
        let dims = self.last.dims;
        let list = |v: &[String]| format!("[{}]", v.join(","));
        let latent = |z: &Latent| {
            let each: Vec<String> = z[..dims].iter().map(|x| num(Some(f64::from(*x)))).collect();
            list(&each)
        };
        let conv: Vec<String> = self.converged_dim_s[..dims]
            .iter()
            .map(|c| num(*c))
            .collect();
        format!(
            "{{\"epoch\":{},\"duration_s\":{},\"truth\":{},\"last\":{},\"converged_s\":{},\"converged_dim_s\":{}}}",
            self.epoch,
            num(Some(self.duration_s)),
            self.last.truth.map_or("null".to_owned(), |z| latent(&z)),
            latent(&self.last.mean),
            num(self.converged_s),
            list(&conv),
        )
    }
}

impl fmt::Display for EpochFigures {
    /// `14.8 s, truth 1.00, last -0.12, converged after 4.3 s`, with the time per dimension
    /// for a latent of more than one.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dims = self.last.dims;
        let truth = self
            .last
            .truth
            .map_or("-".to_owned(), |z| format_latent(&z, dims));
        let conv = |c: Option<f64>| c.map_or("not".to_owned(), |s| format!("{s:.1} s"));
        let all = match self.converged_s {
            Some(s) => format!("converged after {s:.1} s"),
            None => "not converged".to_owned(),
        };
        write!(
            f,
            "{:.1} s, truth {truth}, last {}, {all}",
            self.duration_s,
            format_latent(&self.last.mean, dims)
        )?;
        if dims > 1 && self.last.truth.is_some() {
            let each: Vec<String> = self.converged_dim_s[..dims]
                .iter()
                .map(|c| conv(*c))
                .collect();
            write!(f, " (per dimension: {})", each.join(" / "))?;
        }
        Ok(())
    }
}

/// The least distance of a tracked tick's payload centre to any side of the image, px.
fn edge_margin_px(flight: &Flight) -> Option<f64> {
    flight
        .ticks
        .iter()
        .filter_map(|t| t.obs.filter(tracked))
        .map(|o| {
            let (u, v) = (f64::from(o.u_px), f64::from(o.v_px));
            let (w, h) = (f64::from(IMAGE_PX.0), f64::from(IMAGE_PX.1));
            u.min(w - u).min(v).min(h - v)
        })
        .reduce(f64::min)
}

impl FlightSummary {
    /// The tracking error's lines: over the path, per quarter, lap and task phase.
    fn write_tracking(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Figures in px, "-" where there is none.
        let list = |v: &[Option<f64>]| {
            let each: Vec<String> = v
                .iter()
                .map(|s| s.map_or("-".to_owned(), |e| format!("{e:.1}")))
                .collect();
            each.join(" / ")
        };
        match self.tracking_error_px {
            Some(e) => {
                writeln!(
                    f,
                    "tracking error:   {e:.1} px mean over {} ticks on the path",
                    self.tracked_on_path
                )?;
                writeln!(f, "per quarter:      {} px", list(&self.segment_error_px))?;
                if self.lap_error_px.len() > 1 {
                    writeln!(
                        f,
                        "per lap:          {} px ({} completed)",
                        list(&self.lap_error_px),
                        self.laps_completed
                    )?;
                }
                if self.phase_error_px.len() > 1 {
                    writeln!(f, "per task phase:   {} px", list(&self.phase_error_px))?;
                }
                Ok(())
            }
            None if self.failures.contains(&Failure::NeverStarted) => writeln!(
                f,
                "tracking error:   - (the first waypoint was never reached)"
            ),
            None => writeln!(f, "tracking error:   - (no path was flown)"),
        }
    }
}

impl fmt::Display for FlightSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "ticks:            {} ({} untracked)",
            self.ticks, self.untracked
        )?;
        if let Some(m) = self.edge_margin_px {
            writeln!(
                f,
                "closest to edge:  {m:.1} px (the tracked payload's centre)"
            )?;
        }
        self.write_tracking(f)?;
        if self.failures.is_empty() {
            writeln!(f, "failures:         none")?;
        } else {
            let each: Vec<String> = self.failures.iter().map(|x| x.to_string()).collect();
            writeln!(f, "failures:         {}", each.join(", "))?;
        }
        match self.latent_last {
            Some(l) => {
                let z = format_latent(&l.mean, l.dims);
                match l.truth {
                    Some(t) => {
                        let t = format_latent(&t, l.dims);
                        writeln!(f, "latent:           {z} at the end, truth {t}")?
                    }
                    None => writeln!(f, "latent:           {z} at the end")?,
                }
            }
            None => writeln!(f, "latent:           - (no estimates)")?,
        }
        match self.latent_converged_s {
            Some(s) => writeln!(
                f,
                "latent converged: within {LATENT_TOLERANCE} of the truth after {s:.1} s"
            )?,
            None if self.latent_last.is_some_and(|l| l.truth.is_some()) => {
                writeln!(f, "latent converged: no")?
            }
            None => {}
        }
        if self.epochs.len() > 1 {
            for e in &self.epochs {
                writeln!(f, "  task epoch {}:   {e}", e.epoch)?;
            }
        }
        write!(f, "missed deadlines: {}", self.missed_deadlines)?;
        if !self.missed_by_process.is_empty() {
            let each: Vec<String> = self
                .missed_by_process
                .iter()
                .map(|(p, n)| format!("{p} {n}"))
                .collect();
            write!(f, " ({})", each.join(", "))?;
        }
        writeln!(f)?;
        match self.plan_ms {
            Some((p50, p99)) => writeln!(
                f,
                "plan time:        p50 {p50:.1} ms, p99 {p99:.1} ms; {} of {} plans cut short by the budget",
                self.plans.1, self.plans.0
            ),
            None => writeln!(f, "plan time:        -"),
        }
    }
}

/// A flight as its log is read: each topic's messages by tick.
#[derive(Default)]
struct Reading {
    obs: BTreeMap<u64, PayloadObservation>,
    frames: BTreeMap<u64, PayloadObservation>,
    /// Tick → camera frame the command of that tick was planned from.
    planned_from: BTreeMap<u64, u64>,
    goals: BTreeMap<u64, Waypoints>,
    latents: Vec<(LatentEstimate, Option<SimGroundTruth>)>,
    truth: Option<SimGroundTruth>,
    flight: Flight,
}

impl Reading {
    /// Takes one message of `topic`.
    fn take(&mut self, topic: &str, data: &[u8], path: &Path) -> anyhow::Result<()> {
        let flight = &mut self.flight;
        match topic {
            t if t == PAYLOAD_OBSERVATION.info.name => {
                let o: PayloadObservation = decode(data, path)?;
                self.frames.insert(o.frame_seq, o);
                self.obs.insert(o.header.step, o);
            }
            t if t == VELOCITY_COMMAND.info.name => {
                let c: VelocityCommand = decode(data, path)?;
                self.planned_from.insert(c.header.step, c.obs_frame_seq);
                flight.commands.insert(c.header.step, [c.vx, c.vy, c.vz]);
            }
            t if t == WAYPOINTS.info.name => {
                let w: Waypoints = decode(data, path)?;
                self.goals.insert(w.header.step, w);
            }
            t if t == LATENT_ESTIMATE.info.name => {
                let z = self.truth.filter(|t| t.latent_dims > 0);
                self.latents.push((decode(data, path)?, z));
            }
            t if t == SIM_GROUND_TRUTH.info.name => {
                let g: SimGroundTruth = decode(data, path)?;
                if !(g.payload_u_px.is_finite() && g.payload_v_px.is_finite()) {
                    flight.out_of_frame += 1;
                }
                self.truth = Some(g);
            }
            t if t == TASK_EVENT.info.name => {
                let e: TaskEvent = decode(data, path)?;
                if e.kind().is_some_and(TaskEventKind::flushes_adaptation) {
                    flight.task_changes.push(e.header.step);
                }
            }
            t if t == PLAN_DIAGNOSTICS.info.name => {
                let d: PlanDiagnostics = decode(data, path)?;
                flight.plan_ms.push(f64::from(d.plan_time_ms));
                flight.plans_cut_short += usize::from(d.budget_exhausted != 0);
            }
            t if t == HEALTH.info.name => {
                let h: Health = decode(data, path)?;
                if h.missed_deadlines > 0 {
                    let name = match h.process.as_str() {
                        "" => "unnamed",
                        n => n,
                    };
                    flight
                        .missed_by_process
                        .insert(name.to_owned(), h.missed_deadlines);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The flight: ticks in order, each with the observation its command was planned from
    /// (in real time the camera sends several per tick; the tick's own without commands).
    fn finish(self) -> Flight {
        let mut flight = self.flight;
        let steps: Vec<u64> = if self.planned_from.is_empty() {
            self.obs.keys().copied().collect()
        } else {
            self.planned_from.keys().copied().collect()
        };
        let first = steps.first().copied().unwrap_or(0);
        let period_s = CONTROL_PERIOD_NS as f64 * 1e-9;
        for k in steps {
            let o = match self.planned_from.get(&k) {
                Some(seq) => self.frames.get(seq).copied(),
                None => self.obs.get(&k).copied(),
            };
            flight.ticks.push(Tick {
                step: k,
                t_s: (k - first) as f64 * period_s,
                obs: o,
                goal: self.goals.get(&k).copied(),
            });
        }
        let t0 = self.latents.first().map_or(0, |l| l.0.header.stamp_ns);
        flight.latents = self
            .latents
            .iter()
            .map(|(l, z)| LatentPoint {
                step: l.header.step,
                t_s: l.header.stamp_ns.saturating_sub(t0) as f64 * 1e-9,
                dims: usize::from(z.map_or(l.dims, |z| z.latent_dims.min(l.dims)))
                    .clamp(1, MAX_LATENT_DIMS),
                mean: l.mean,
                sigma: l.sigma,
                truth: z.map(|z| z.latent),
                epoch: l.task_epoch,
            })
            .collect();
        flight.plan_ms.sort_by(f64::total_cmp);
        flight
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use shared_types::TrackState;

    /// A tick at waypoint `index` of an 8-point closed path, `e` px right of it (`None`:
    /// untracked).
    fn tick(step: u64, index: u32, e: Option<f32>) -> Tick {
        let mut w = Waypoints {
            index,
            path_points: 8,
            count: 1,
            started: 1,
            ..Default::default()
        };
        w.u_px[0] = 100.0;
        let obs = PayloadObservation {
            u_px: 100.0 + e.unwrap_or(0.0),
            track_state: if e.is_some() {
                TrackState::Stable.to_wire()
            } else {
                TrackState::None.to_wire()
            },
            ..Default::default()
        };
        Tick {
            step,
            t_s: step as f64 * 0.25,
            obs: Some(obs),
            goal: Some(w),
        }
    }

    #[test]
    fn laps_are_scored_apart_and_counted_when_flown_to_their_last_waypoint() {
        let mut f = Flight::default();
        // Lap 0: 4 px; lap 1: 2 px with one untracked tick; lap 2: 6 px, not finished.
        for i in 0..8 {
            f.ticks.push(tick(i, i as u32, Some(4.0)));
        }
        for i in 8..16 {
            let e = if i == 9 { None } else { Some(2.0) };
            f.ticks.push(tick(i, i as u32, e));
        }
        for i in 16..19 {
            f.ticks.push(tick(i, i as u32, Some(6.0)));
        }
        f.task_changes = vec![8];
        let (laps, completed) = f.laps();
        assert_eq!(laps, vec![Some(4.0), Some(2.0), Some(6.0)]);
        assert_eq!(completed, 2);
        let s = FlightSummary::of(&f);
        assert_eq!(s.lap_error_px.len(), 3);
        // Cut at the task change of tick 8: 4 px before, (7 × 2 + 3 × 6) / 10 after.
        assert_eq!(s.phase_error_px.len(), 2);
        assert!((s.phase_error_px[0].unwrap() - 4.0).abs() < 1e-12);
        assert!((s.phase_error_px[1].unwrap() - 3.2).abs() < 1e-12);
        assert!(s
            .to_json(Path::new("x"))
            .contains("\"lap_error_px\":[4.0000,2.0000,6.0000],\"laps_completed\":2"));
    }

    /// An estimate at `t_s` of a 2-D latent whose truth is (1, -1).
    fn point(t_s: f64, mean: [f32; 2]) -> LatentPoint {
        LatentPoint {
            step: (t_s * 4.0) as u64,
            t_s,
            dims: 2,
            mean: [mean[0], mean[1], 0.0, 0.0],
            sigma: [0.1; MAX_LATENT_DIMS],
            truth: Some([1.0, -1.0, 0.0, 0.0]),
            epoch: 0,
        }
    }

    #[test]
    fn the_first_entry_within_tolerance_comes_before_convergence_for_good() {
        let p = |t_s: f64, z: f32| point(t_s, [z, -1.0]);
        // In at 1 s, out again at 2 s, in for good from 3 s.
        let pts = [
            p(0.0, 0.0),
            p(1.0, 0.9),
            p(2.0, 0.5),
            p(3.0, 1.1),
            p(4.0, 1.0),
        ];
        assert_eq!(first_within_s(&pts, Dims::All), Some(1.0));
        assert_eq!(convergence_s(&pts, Dims::All), Some(3.0));
        assert_eq!(first_within_s(&pts[..1], Dims::All), None);
    }

    #[test]
    fn a_2d_latent_converges_when_every_dimension_has() {
        // Dimension 0 in from 1 s, dimension 1 from 3 s.
        let pts = [
            point(0.0, [0.0, 0.0]),
            point(1.0, [0.9, 0.0]),
            point(2.0, [1.1, -0.5]),
            point(3.0, [1.0, -0.9]),
            point(4.0, [1.0, -1.0]),
        ];
        assert_eq!(convergence_s(&pts, Dims::One(0)), Some(1.0));
        assert_eq!(convergence_s(&pts, Dims::One(1)), Some(3.0));
        assert_eq!(convergence_s(&pts, Dims::All), Some(3.0));
        let e = EpochFigures::of(&pts).unwrap();
        assert_eq!(
            e.to_string(),
            "4.0 s, truth (1.00, -1.00), last (1.00, -1.00), converged after 3.0 s \
             (per dimension: 1.0 s / 3.0 s)"
        );
        assert_eq!(
            e.json(),
            "{\"epoch\":0,\"duration_s\":4.0000,\"truth\":[1.0000,-1.0000],\"last\":[1.0000,-1.0000],\
             \"converged_s\":3.0000,\"converged_dim_s\":[1.0000,3.0000]}"
        );
        // Leaving in one dimension is leaving.
        let out = [point(0.0, [1.0, -1.0]), point(1.0, [1.0, -0.5])];
        assert_eq!(convergence_s(&out, Dims::All), None);
        assert_eq!(convergence_s(&out, Dims::One(0)), Some(0.0));
    }
}
