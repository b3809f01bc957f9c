//! [`Liveness`]: who was last heard when, and who has been silent past their bound.
//!
//! A process's heartbeat is its `Health` report. One that reported itself running (or
//! degraded) and then stops reporting is taken as hung (a SIGSTOP, a deadlock, a loop stuck
//! in a syscall) once it has been silent for its bound; each silence is reported once, and
//! the pid is then forgotten (its restart reports under a new pid). A process starting up
//! (a take-off, a model loading) or stopping (a landing) is not watched: those waits are
//! long by design.

use std::collections::BTreeMap;

use serde::Deserialize;

/// `[watchdog]` (each key defaults to the value below).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// Seconds of silence after which a process not named in `silent_s` counts as hung: 5,
    /// a 1 s Health period (`runtime::HEALTH_PERIOD_NS`) more than the stalls the other
    /// failsafes ride out (a planner stopped for 2 s: the link hovers; for 3 s: it lands
    /// the drone), so the watchdog never ends a run they would have saved.
    pub default_silent_s: f64,
    /// The bound per process name. Default: `tello_link` 0.5 s, two of its heartbeats (it
    /// reports every control period; a stopped link leaves the drone flying its last rc, so
    /// it is the one to notice first).
    pub silent_s: BTreeMap<String, f64>,
    /// Seconds between checks.
    pub poll_s: f64,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self {
            default_silent_s: 5.0,
            silent_s: BTreeMap::from([("tello_link".to_owned(), 0.5)]),
            poll_s: 0.05,
        }
    }
}

impl WatchdogConfig {
    /// Why the config is unusable, if it is: (key, reason).
    pub fn check(&self) -> Result<(), (String, String)> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(self.default_silent_s) {
            return Err(("default_silent_s".into(), "must be seconds > 0".into()));
        }
        if !positive(self.poll_s) {
            return Err(("poll_s".into(), "must be seconds > 0".into()));
        }
        if let Some((name, _)) = self.silent_s.iter().find(|(_, s)| !positive(**s)) {
            return Err((format!("silent_s.{name}"), "must be seconds > 0".into()));
        }
        Ok(())
    }

    /// The bound of `process`, in ns.
    fn bound_ns(&self, process: &str) -> u64 {
        let s = self
            .silent_s
            .get(process)
            .copied()
            .unwrap_or(self.default_silent_s);
        (s * 1e9) as u64
    }
}

/// One process instance heard from.
#[derive(Debug, Clone)]
struct Heard {
    process: String,
    last_ns: u64,
    bound_ns: u64,
}

/// A process silent past its bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Silent {
    /// Its name.
    pub process: String,
    /// Its pid (as it reported it).
    pub pid: u32,
    /// Seconds since it was last heard.
    pub silent_s: f64,
}

/// The heartbeats heard, per pid.
#[derive(Debug, Clone)]
pub struct Liveness {
    cfg: WatchdogConfig,
    heard: BTreeMap<u32, Heard>,
}

impl Liveness {
    /// Nobody heard yet.
    pub fn new(cfg: WatchdogConfig) -> Self {
        Self {
            cfg,
            heard: BTreeMap::new(),
        }
    }

    /// `process` (pid `pid`) reported at `now_ns` (the watchdog's clock: when it was
    /// received); `working`: it said it is running or degraded (not starting or stopping,
    /// whose silences are expected).
    pub fn heard(&mut self, process: &str, pid: u32, working: bool, now_ns: u64) {
        if !working {
            self.heard.remove(&pid);
            return;
        }
        let bound_ns = self.cfg.bound_ns(process);
        let h = self.heard.entry(pid).or_insert_with(|| Heard {
            process: process.to_owned(),
            last_ns: now_ns,
            bound_ns,
        });
        h.last_ns = h.last_ns.max(now_ns);
    }

    /// Calls `on_silent` for each process silent past its bound at `now_ns` and forgets it.
    pub fn expire(&mut self, now_ns: u64, mut on_silent: impl FnMut(Silent)) {
        self.heard.retain(|&pid, h| {
            let quiet = now_ns.saturating_sub(h.last_ns);
            if quiet <= h.bound_ns {
                return true;
            }
            on_silent(Silent {
                process: h.process.clone(),
                pid,
                silent_s: quiet as f64 * 1e-9,
            });
            false
        });
    }

    /// Process instances being watched.
    #[cfg(test)]
    fn watched(&self) -> usize {
        self.heard.len()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const MS: u64 = 1_000_000;

    fn silent(l: &mut Liveness, now_ns: u64) -> Vec<Silent> {
        let mut out = Vec::new();
        l.expire(now_ns, |s| out.push(s));
        out
    }

    #[test]
    fn a_working_process_silent_past_its_bound_is_reported_once_a_starting_or_stopping_one_never() {
        let mut l = Liveness::new(WatchdogConfig::default());
        l.heard("tello_link", 10, true, 0);
        l.heard("mpc_planner", 11, true, 0);
        l.heard("logger", 12, true, 0);
        l.heard("logger", 12, false, 100 * MS); // shutting down: not watched
        l.heard("sim_world", 13, false, 0); // starting: not watched
        for t in (0..=500).step_by(250) {
            l.heard("tello_link", 10, true, t * MS);
        }
        // The link's bound is 0.5 s after its last report (at 0.5 s).
        assert!(silent(&mut l, 1000 * MS).is_empty());
        let s = silent(&mut l, 1001 * MS);
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].process.as_str(), s[0].pid), ("tello_link", 10));
        assert!((s[0].silent_s - 0.501).abs() < 1e-9);
        assert!(silent(&mut l, 2000 * MS).is_empty(), "reported once");
        // The planner: the default 5 s.
        assert!(silent(&mut l, 5000 * MS).is_empty());
        let s = silent(&mut l, 5001 * MS);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].process, "mpc_planner");
        assert_eq!(l.watched(), 0);
        // A restart reports under a new pid and is watched again.
        l.heard("tello_link", 20, true, 6000 * MS);
        assert_eq!(l.watched(), 1);
    }

    #[test]
    fn a_bad_bound_names_its_key() {
        let mut cfg = WatchdogConfig::default();
        assert!(cfg.check().is_ok());
        cfg.silent_s.insert("camera_tracker".into(), 0.0);
        assert_eq!(cfg.check().unwrap_err().0, "silent_s.camera_tracker");
        cfg.default_silent_s = f64::NAN;
        assert_eq!(cfg.check().unwrap_err().0, "default_silent_s");
    }
}
