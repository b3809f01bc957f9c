//! [`Probe`]: an optional excitation after a task change (issue 15, item 5) — a small
//! square-wave dither added to the planned command for a few seconds, so that the
//! transitions the latent is inferred from show more of the payload's swing and weight than
//! a smooth flight along the path does. Off unless `[mpc_planner.probe] duration_s` > 0.

use crate::model::history::ACTION_DIM;

/// `[mpc_planner.probe]` (each key defaults to the value below).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProbeConfig {
    /// Seconds of dither after each task change (the flight's start included); 0: off.
    pub duration_s: f32,
    /// Amplitude per axis (vx, vy, vz), in normalised command units.
    pub amplitude: [f32; ACTION_DIM],
    /// Period of the square wave, s: near the pendulum's own, 2π√(L/g) = 0.9–1.4 s for the
    /// family's 20–50 cm strings, so the swing it excites is large for its amplitude.
    pub period_s: f32,
}

impl Default for ProbeConfig {
    fn default() -> Self {
        Self {
            duration_s: 0.0,
            // Sideways (the swing shows the length) and up–down (the load shows the mass);
            // not in depth, which the camera sees only as area.
            amplitude: [0.2, 0.0, 0.2],
            period_s: 1.0,
        }
    }
}

impl ProbeConfig {
    /// Why the config is unusable, if it is.
    pub fn check(&self) -> Result<(), String> {
        if !(self.duration_s.is_finite() && self.duration_s >= 0.0) {
            return Err("duration_s must be a number of seconds >= 0 (0: off)".into());
        }
        if !self.amplitude.iter().all(|a| (0.0..=1.0).contains(a)) {
            return Err("amplitude must be in [0, 1] on each axis".into());
        }
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err("period_s must be a number of seconds > 0".into());
        }
        Ok(())
    }
}

/// The dither's state: ticks left of the current probe and its phase.
#[derive(Debug, Clone)]
pub struct Probe {
    cfg: ProbeConfig,
    /// Ticks one probe lasts.
    ticks: u32,
    /// Ticks per half period (at least 1).
    half_period: u32,
    /// Ticks into the current probe (`ticks`: none running).
    at: u32,
}

impl Probe {
    /// A probe for a controller ticking every `period_s`; idle until [`Probe::restart`].
    pub fn new(cfg: ProbeConfig, period_s: f32) -> Self {
        let ticks = (cfg.duration_s / period_s).round() as u32;
        Self {
            cfg,
            ticks,
            half_period: ((cfg.period_s / period_s / 2.0).round() as u32).max(1),
            at: ticks,
        }
    }

    /// A task changed: dither from the next tick on.
    pub fn restart(&mut self) {
        self.at = 0;
    }

    /// Whether a probe is running.
    pub fn active(&self) -> bool {
        self.at < self.ticks
    }

    /// Adds this tick's dither to `a` (clamped to the command's ±1) and moves on a tick.
    pub fn apply(&mut self, a: &mut [f32; ACTION_DIM]) {
        if !self.active() {
            return;
        }
        let sign = if (self.at / self.half_period).is_multiple_of(2) {
            1.0
        } else {
            -1.0
        };
        for (x, amp) in a.iter_mut().zip(self.cfg.amplitude) {
            *x = (*x + sign * amp).clamp(-1.0, 1.0);
        }
        self.at += 1;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_probe_dithers_for_its_duration_after_each_restart_and_never_otherwise() {
        let cfg = ProbeConfig {
            duration_s: 1.5,
            amplitude: [0.2, 0.0, 0.5],
            period_s: 1.0,
        };
        let mut p = Probe::new(cfg, 0.25);
        let mut seen = Vec::new();
        let step = |p: &mut Probe| {
            let mut a = [0.0, 0.1, 0.8];
            p.apply(&mut a);
            a
        };
        assert_eq!(step(&mut p), [0.0, 0.1, 0.8], "idle before a task change");
        p.restart();
        for _ in 0..8 {
            seen.push(step(&mut p));
        }
        // 6 ticks of a square wave of 2 ticks per half period, clamped at +1; then nothing.
        let (hi, lo) = ([0.2, 0.1, 1.0], [-0.2, 0.1, 0.3]);
        let want = [hi, hi, lo, lo, hi, hi, [0.0, 0.1, 0.8], [0.0, 0.1, 0.8]];
        for (got, want) in seen.iter().zip(want) {
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-6, "{seen:?}");
            }
        }
        p.restart();
        assert!(p.active());
        assert!(ProbeConfig::default().check().is_ok());
        let off = Probe::new(ProbeConfig::default(), 0.25);
        assert!(!off.active());
        let bad = ProbeConfig {
            amplitude: [1.5, 0.0, 0.0],
            ..cfg
        };
        assert!(bad.check().unwrap_err().contains("amplitude"));
    }
}
