//! [`Flight`]: the time series of one flight log, and [`FlightSummary`], its figures.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use anyhow::Context;
use shared_types::topics::{
    HEALTH, LATENT_ESTIMATE, PAYLOAD_OBSERVATION, PLAN_DIAGNOSTICS, SIM_GROUND_TRUTH,
    VELOCITY_COMMAND, WAYPOINTS,
};
use shared_types::{
    Health, LatentEstimate, PayloadObservation, PlanDiagnostics, SimGroundTruth, TrackState,
    VelocityCommand, Waypoints, WireMessage,
};

/// Distance from the truth within which the latent estimate counts as converged.
pub const LATENT_TOLERANCE: f32 = 0.25;
/// Path segments the tracking error is reported for (quarters of the waypoints).
pub const SEGMENTS: usize = 4;
/// Image size of the error metric.
const IMAGE_PX: (f32, f32) = (640.0, 480.0);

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
    /// Seconds since the first estimate.
    pub t_s: f64,
    /// Mean of dimension 0.
    pub mean: f32,
    /// Standard deviation of dimension 0.
    pub sigma: f32,
    /// The true latent then, if the simulator logged it.
    pub truth: Option<f32>,
    /// Task epoch (changes at a pickup or dropoff).
    pub epoch: u32,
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
    /// The last missed-deadline count each process reported.
    pub missed_by_process: BTreeMap<String, u64>,
    /// Ticks at which the true payload was outside the image.
    pub out_of_frame: usize,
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
    matches!(o.track(), Some(TrackState::Stable | TrackState::Held))
}

impl Flight {
    /// Reads the flight from `path`.
    pub fn from_log(path: &Path) -> anyhow::Result<Self> {
        let mut obs: BTreeMap<u64, PayloadObservation> = BTreeMap::new();
        let mut frames: BTreeMap<u64, PayloadObservation> = BTreeMap::new();
        // Tick → camera frame the command of that tick was planned from.
        let mut planned_from: BTreeMap<u64, u64> = BTreeMap::new();
        let mut goals: BTreeMap<u64, Waypoints> = BTreeMap::new();
        let mut latents: Vec<(LatentEstimate, Option<f32>)> = Vec::new();
        let mut truth: Option<SimGroundTruth> = None;
        let mut flight = Flight::default();
        let mut error: Option<anyhow::Error> = None;
        flight_log::read_log(path, |m| {
            if error.is_some() {
                return;
            }
            let r = (|| -> anyhow::Result<()> {
                match m.topic {
                    t if t == PAYLOAD_OBSERVATION.info.name => {
                        let o: PayloadObservation = decode(m.data, path)?;
                        frames.insert(o.frame_seq, o);
                        obs.insert(o.header.step, o);
                    }
                    t if t == VELOCITY_COMMAND.info.name => {
                        let c: VelocityCommand = decode(m.data, path)?;
                        planned_from.insert(c.header.step, c.obs_frame_seq);
                    }
                    t if t == WAYPOINTS.info.name => {
                        let w: Waypoints = decode(m.data, path)?;
                        goals.insert(w.header.step, w);
                    }
                    t if t == LATENT_ESTIMATE.info.name => {
                        let z = truth.filter(|t| t.latent_dims > 0).map(|t| t.latent[0]);
                        latents.push((decode(m.data, path)?, z));
                    }
                    t if t == SIM_GROUND_TRUTH.info.name => {
                        let g: SimGroundTruth = decode(m.data, path)?;
                        if !(g.payload_u_px.is_finite() && g.payload_v_px.is_finite()) {
                            flight.out_of_frame += 1;
                        }
                        truth = Some(g);
                    }
                    t if t == PLAN_DIAGNOSTICS.info.name => {
                        let d: PlanDiagnostics = decode(m.data, path)?;
                        flight.plan_ms.push(f64::from(d.plan_time_ms));
                    }
                    t if t == HEALTH.info.name => {
                        let h: Health = decode(m.data, path)?;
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
            })();
            if let Err(e) = r {
                error = Some(e);
            }
        })?;
        if let Some(e) = error {
            return Err(e);
        }
        // A tick's observation is the one its command was planned from (in real time the
        // camera sends several per tick); the tick's own otherwise.
        let steps: Vec<u64> = if planned_from.is_empty() {
            obs.keys().copied().collect()
        } else {
            planned_from.keys().copied().collect()
        };
        let first = steps.first().copied().unwrap_or(0);
        let period_s = 0.25;
        for k in steps {
            let o = match planned_from.get(&k) {
                Some(seq) => frames.get(seq).copied(),
                None => obs.get(&k).copied(),
            };
            flight.ticks.push(Tick {
                step: k,
                t_s: (k - first) as f64 * period_s,
                obs: o,
                goal: goals.get(&k).copied(),
            });
        }
        let t0 = latents.first().map_or(0, |l| l.0.header.stamp_ns);
        flight.latents = latents
            .iter()
            .map(|(l, z)| LatentPoint {
                t_s: l.header.stamp_ns.saturating_sub(t0) as f64 * 1e-9,
                mean: l.mean[0],
                sigma: l.sigma[0],
                truth: *z,
                epoch: l.task_epoch,
            })
            .collect();
        flight.plan_ms.sort_by(f64::total_cmp);
        Ok(flight)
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
            if let Some(o) = obs.filter(|o| tracked(o) && w.count > 0) {
                let e = f64::from(o.u_px - w.u_px[0]).hypot(f64::from(o.v_px - w.v_px[0]));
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
                if !(tracked(&o) && w.started == 1 && w.count > 0) {
                    return None;
                }
                let points = (w.path_points as usize).max(1);
                let seg = (w.index as usize * SEGMENTS / points).min(SEGMENTS - 1);
                let e = f64::from(o.u_px - w.u_px[0]).hypot(f64::from(o.v_px - w.v_px[0]));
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
    /// Ticks that count in the tracking error.
    pub tracked_on_path: usize,
    /// Ticks at which the payload was not tracked.
    pub untracked: usize,
    /// What went wrong, if anything.
    pub failures: Vec<Failure>,
    /// The last latent estimate (mean of dimension 0) and the true latent, if logged.
    pub latent_final: Option<(f32, Option<f32>)>,
    /// Seconds from the first estimate (of the last task epoch) until the estimate stays
    /// within [`LATENT_TOLERANCE`] of the truth.
    pub latent_converged_s: Option<f64>,
    /// Seconds from the same first estimate until the estimate first comes within
    /// [`LATENT_TOLERANCE`] of the truth.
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
}

/// The latent figures of one task epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochFigures {
    /// The epoch.
    pub epoch: u32,
    /// Its true latent (dimension 0), if logged.
    pub truth: Option<f32>,
    /// The last estimate in it.
    pub last: f32,
    /// Seconds from its first estimate to convergence (`None`: not converged).
    pub converged_s: Option<f64>,
    /// Its duration in seconds.
    pub duration_s: f64,
}

/// Seconds from the start of `points` until the estimate first comes within tolerance.
pub fn first_within_s(points: &[LatentPoint]) -> Option<f64> {
    let first = points.first()?;
    let z = points.last()?.truth?;
    points
        .iter()
        .find(|l| (l.mean - l.truth.unwrap_or(z)).abs() <= LATENT_TOLERANCE)
        .map(|l| l.t_s - first.t_s)
}

/// Seconds from the start of `points` until the estimate stays within tolerance.
pub fn convergence_s(points: &[LatentPoint]) -> Option<f64> {
    let first = points.first()?;
    let z = points.last()?.truth?;
    let last_out = points
        .iter()
        .rposition(|l| (l.mean - l.truth.unwrap_or(z)).abs() > LATENT_TOLERANCE);
    match last_out {
        None => Some(0.0),
        Some(i) if i + 1 < points.len() => Some(points[i + 1].t_s - first.t_s),
        Some(_) => None,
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
        if !goals.iter().any(|w| w.started == 1) {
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
                        && !(0.0..IMAGE_PX.0).contains(&o.u_px)
                        && !(0.0..IMAGE_PX.1).contains(&o.v_px)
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
        let mut epochs = Vec::new();
        let mut i = 0;
        let l = &flight.latents;
        while i < l.len() {
            let j = l[i..]
                .iter()
                .position(|p| p.epoch != l[i].epoch)
                .map_or(l.len(), |n| i + n);
            let part = &l[i..j];
            epochs.push(EpochFigures {
                epoch: l[i].epoch,
                truth: part.last().and_then(|p| p.truth),
                last: part.last().map_or(f32::NAN, |p| p.mean),
                converged_s: convergence_s(part),
                duration_s: part.last().map_or(0.0, |p| p.t_s) - l[i].t_s,
            });
            i = j;
        }
        let p = &flight.plan_ms;
        let (lap_error_px, laps_completed) = flight.laps();
        Self {
            ticks: flight.ticks.len(),
            tracking_error_px: mean(&mut errors.iter().map(|e| e.2)),
            segment_error_px,
            lap_error_px,
            laps_completed,
            tracked_on_path: errors.len(),
            untracked,
            failures,
            latent_final: flight.latents.last().map(|l| (l.mean, l.truth)),
            latent_converged_s: convergence_s(&flight.latents[since..]),
            latent_first_within_s: first_within_s(&flight.latents[since..]),
            epochs,
            missed_deadlines: flight
                .missed_by_process
                .values()
                .copied()
                .max()
                .unwrap_or(0),
            missed_by_process: flight.missed_by_process.clone(),
            plan_ms: (!p.is_empty()).then(|| (percentile(p, 0.5), percentile(p, 0.99))),
        }
    }

    /// The figures as one JSON object (for scripts that aggregate many flights).
    pub fn to_json(&self, log: &Path) -> String {
        let num = |v: Option<f64>| v.map_or("null".to_owned(), |x| format!("{x:.4}"));
        let segs: Vec<String> = self.segment_error_px.iter().map(|s| num(*s)).collect();
        let laps: Vec<String> = self.lap_error_px.iter().map(|s| num(*s)).collect();
        let fails: Vec<String> = self.failures.iter().map(|f| format!("\"{f}\"")).collect();
        format!(
            "{{\"log\":{:?},\"ticks\":{},\"tracking_error_px\":{},\"segment_error_px\":[{}],\"lap_error_px\":[{}],\"laps_completed\":{},\"failures\":[{}],\"latent_final\":{},\"latent_truth\":{},\"latent_converged_s\":{},\"latent_first_within_s\":{},\"missed_deadlines\":{},\"plan_ms_p50\":{},\"plan_ms_p99\":{}}}",
            log.display().to_string(),
            self.ticks,
            num(self.tracking_error_px),
            segs.join(","),
            laps.join(","),
            self.laps_completed,
            fails.join(","),
            num(self.latent_final.map(|l| f64::from(l.0))),
            num(self.latent_final.and_then(|l| l.1).map(f64::from)),
            num(self.latent_converged_s),
            num(self.latent_first_within_s),
            self.missed_deadlines,
            num(self.plan_ms.map(|p| p.0)),
            num(self.plan_ms.map(|p| p.1)),
        )
    }
}

impl fmt::Display for FlightSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "ticks:            {} ({} untracked)",
            self.ticks, self.untracked
        )?;
        match self.tracking_error_px {
            Some(e) => {
                writeln!(
                    f,
                    "tracking error:   {e:.1} px mean over {} ticks on the path",
                    self.tracked_on_path
                )?;
                let segs: Vec<String> = self
                    .segment_error_px
                    .iter()
                    .map(|s| s.map_or("-".to_owned(), |e| format!("{e:.1}")))
                    .collect();
                writeln!(f, "per quarter:      {} px", segs.join(" / "))?;
                if self.lap_error_px.len() > 1 {
                    let laps: Vec<String> = self
                        .lap_error_px
                        .iter()
                        .map(|s| s.map_or("-".to_owned(), |e| format!("{e:.1}")))
                        .collect();
                    writeln!(
                        f,
                        "per lap:          {} px ({} completed)",
                        laps.join(" / "),
                        self.laps_completed
                    )?;
                }
            }
            None => writeln!(
                f,
                "tracking error:   - (the first waypoint was never reached)"
            )?,
        }
        if self.failures.is_empty() {
            writeln!(f, "failures:         none")?;
        } else {
            let each: Vec<String> = self.failures.iter().map(|x| x.to_string()).collect();
            writeln!(f, "failures:         {}", each.join(", "))?;
        }
        match self.latent_final {
            Some((z, Some(t))) => writeln!(f, "latent:           {z:.2} at the end, truth {t:.2}")?,
            Some((z, None)) => writeln!(f, "latent:           {z:.2} at the end")?,
            None => writeln!(f, "latent:           - (no estimates)")?,
        }
        match self.latent_converged_s {
            Some(s) => writeln!(
                f,
                "latent converged: within {LATENT_TOLERANCE} of the truth after {s:.1} s"
            )?,
            None if self.latent_final.is_some_and(|l| l.1.is_some()) => {
                writeln!(f, "latent converged: no")?
            }
            None => {}
        }
        if self.epochs.len() > 1 {
            for e in &self.epochs {
                let truth = e.truth.map_or("-".to_owned(), |z| format!("{z:.2}"));
                let conv = e.converged_s.map_or("not converged".to_owned(), |s| {
                    format!("converged after {s:.1} s")
                });
                writeln!(
                    f,
                    "  task epoch {}:   {:.1} s, truth {truth}, last {:.2}, {conv}",
                    e.epoch, e.duration_s, e.last
                )?;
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
            Some((p50, p99)) => writeln!(f, "plan time:        p50 {p50:.1} ms, p99 {p99:.1} ms"),
            None => writeln!(f, "plan time:        -"),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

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
        let (laps, completed) = f.laps();
        assert_eq!(laps, vec![Some(4.0), Some(2.0), Some(6.0)]);
        assert_eq!(completed, 2);
        let s = FlightSummary::of(&f);
        assert_eq!(s.lap_error_px.len(), 3);
        assert!(s
            .to_json(Path::new("x"))
            .contains("\"lap_error_px\":[4.0000,2.0000,6.0000],\"laps_completed\":2"));
    }

    #[test]
    fn the_first_entry_within_tolerance_comes_before_convergence_for_good() {
        let p = |t_s: f64, mean: f32| LatentPoint {
            t_s,
            mean,
            sigma: 0.1,
            truth: Some(1.0),
            epoch: 0,
        };
        // In at 1 s, out again at 2 s, in for good from 3 s.
        let pts = [
            p(0.0, 0.0),
            p(1.0, 0.9),
            p(2.0, 0.5),
            p(3.0, 1.1),
            p(4.0, 1.0),
        ];
        assert_eq!(first_within_s(&pts), Some(1.0));
        assert_eq!(convergence_s(&pts), Some(3.0));
        assert_eq!(first_within_s(&pts[..1]), None);
    }
}
