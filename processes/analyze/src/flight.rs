//! [`FlightSummary`]: the figures of one flight log, computed from its messages.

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

/// Figures of one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightSummary {
    /// Ticks with an observation.
    pub ticks: usize,
    /// Mean L2 distance in pixels between the payload and the current waypoint, over the
    /// tracked ticks after the first waypoint was reached (`None` if it never was).
    pub tracking_error_px: Option<f64>,
    /// Ticks that count in the tracking error.
    pub tracked_on_path: usize,
    /// Ticks at which the payload was not tracked.
    pub untracked: usize,
    /// The last latent estimate (mean of dimension 0) and the true latent, if logged.
    pub latent_final: Option<(f32, Option<f32>)>,
    /// Seconds from the first estimate until the estimate stays within 0.25 of the truth.
    pub latent_converged_s: Option<f64>,
    /// Largest missed-deadline count any process reported.
    pub missed_deadlines: u64,
    /// The missed deadlines each process reported last (those with any).
    pub missed_by_process: BTreeMap<String, u64>,
    /// Plan time p50 and p99 in ms.
    pub plan_ms: Option<(f64, f64)>,
}

fn decode<T: WireMessage>(data: &[u8], path: &Path) -> anyhow::Result<T> {
    T::from_json(data)
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("{}: a {} message", path.display(), T::TYPE_NAME))
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

impl FlightSummary {
    /// Reads `path` and computes the figures.
    pub fn from_log(path: &Path) -> anyhow::Result<Self> {
        let mut obs: BTreeMap<u64, PayloadObservation> = BTreeMap::new();
        let mut frames: BTreeMap<u64, PayloadObservation> = BTreeMap::new();
        // Tick → camera frame the command of that tick was planned from.
        let mut planned_from: BTreeMap<u64, u64> = BTreeMap::new();
        let mut goals: BTreeMap<u64, Waypoints> = BTreeMap::new();
        let mut latents: Vec<LatentEstimate> = Vec::new();
        let mut truth: Option<SimGroundTruth> = None;
        let mut plan_ms = Vec::new();
        let mut missed = 0u64;
        let mut missed_by_process = BTreeMap::new();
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
                    t if t == LATENT_ESTIMATE.info.name => latents.push(decode(m.data, path)?),
                    t if t == SIM_GROUND_TRUTH.info.name => truth = Some(decode(m.data, path)?),
                    t if t == PLAN_DIAGNOSTICS.info.name => {
                        let d: PlanDiagnostics = decode(m.data, path)?;
                        plan_ms.push(f64::from(d.plan_time_ms));
                    }
                    t if t == HEALTH.info.name => {
                        let h: Health = decode(m.data, path)?;
                        missed = missed.max(h.missed_deadlines);
                        if h.missed_deadlines > 0 {
                            missed_by_process
                                .insert(h.process.as_str().to_owned(), h.missed_deadlines);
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
        let mut errors = Vec::new();
        let mut untracked = 0;
        // A tick's observation is the one its command was planned from (in real time the
        // camera sends several per tick); the tick's own otherwise.
        let tick_obs: BTreeMap<u64, PayloadObservation> = if planned_from.is_empty() {
            obs
        } else {
            planned_from
                .iter()
                .filter_map(|(&k, seq)| frames.get(seq).map(|o| (k, *o)))
                .collect()
        };
        for (k, o) in &tick_obs {
            let tracked = matches!(o.track(), Some(TrackState::Stable | TrackState::Held));
            if !tracked {
                untracked += 1;
                continue;
            }
            if let Some(w) = goals.get(k).filter(|w| w.started == 1 && w.count > 0) {
                errors.push(f64::from(o.u_px - w.u_px[0]).hypot(f64::from(o.v_px - w.v_px[0])));
            }
        }
        let true_z = truth.filter(|t| t.latent_dims > 0).map(|t| t.latent[0]);
        let latent_final = latents.last().map(|l| (l.mean[0], true_z));
        let latent_converged_s = true_z.and_then(|z| {
            let first = latents.first()?.header.stamp_ns;
            // The last time the estimate was outside 0.25 of the truth; converged after it.
            let last_out = latents.iter().rposition(|l| (l.mean[0] - z).abs() > 0.25);
            match last_out {
                None => Some(0.0),
                Some(i) if i + 1 < latents.len() => {
                    Some((latents[i + 1].header.stamp_ns.saturating_sub(first)) as f64 * 1e-9)
                }
                Some(_) => None,
            }
        });
        plan_ms.sort_by(f64::total_cmp);
        Ok(Self {
            ticks: tick_obs.len(),
            tracking_error_px: (!errors.is_empty())
                .then(|| errors.iter().sum::<f64>() / errors.len() as f64),
            tracked_on_path: errors.len(),
            untracked,
            latent_final,
            latent_converged_s,
            missed_deadlines: missed,
            missed_by_process,
            plan_ms: (!plan_ms.is_empty())
                .then(|| (percentile(&plan_ms, 0.5), percentile(&plan_ms, 0.99))),
        })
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
            Some(e) => writeln!(
                f,
                "tracking error:   {e:.1} px mean over {} ticks on the path",
                self.tracked_on_path
            )?,
            None => writeln!(
                f,
                "tracking error:   - (the first waypoint was never reached)"
            )?,
        }
        match self.latent_final {
            Some((z, Some(t))) => writeln!(f, "latent:           {z:.2} at the end, truth {t:.2}")?,
            Some((z, None)) => writeln!(f, "latent:           {z:.2} at the end")?,
            None => writeln!(f, "latent:           - (no estimates)")?,
        }
        match self.latent_converged_s {
            Some(s) => writeln!(
                f,
                "latent converged: within 0.25 of the truth after {s:.1} s"
            )?,
            None if self.latent_final.is_some_and(|l| l.1.is_some()) => {
                writeln!(f, "latent converged: no")?
            }
            None => {}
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
