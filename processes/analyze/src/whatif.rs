//! A what-if log (`replay --out`): the replay's figures beside the recorded flight's. Open
//! loop: the replayed commands were never flown, so the observations — and so the tracking
//! error against the replay's own waypoints — are the recorded flight's; what the replay
//! changes is its estimates (scored against the recorded truth) and its commands.

use std::fmt;
use std::path::Path;

use crate::flight::{Flight, FlightSummary};

/// The replay's figures.
#[derive(Debug, Clone)]
pub struct WhatIf {
    /// The replay's flight summary (its estimates, waypoints, plans; the recorded inputs).
    pub summary: FlightSummary,
    /// Ticks with a command in both runs.
    pub compared: usize,
    /// Of those, the ticks whose command differs.
    pub changed: usize,
    /// The mean distance between the two runs' commands (normalised velocity units).
    pub mean_change: Option<f64>,
}

impl WhatIf {
    /// The replay `whatif` against the `recorded` flight.
    pub fn of(recorded: &Flight, whatif: &Flight) -> Self {
        let mut compared = 0;
        let mut changed = 0;
        let mut sum = 0.0;
        for (k, a) in &recorded.commands {
            let Some(b) = whatif.commands.get(k) else {
                continue;
            };
            compared += 1;
            changed += usize::from(a != b);
            let d2: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
            sum += f64::from(d2.sqrt());
        }
        Self {
            summary: FlightSummary::of(whatif),
            compared,
            changed,
            mean_change: (compared > 0).then(|| sum / compared as f64),
        }
    }

    /// The figures as a JSON value (the replay's summary with the command comparison).
    pub fn to_json(&self, log: &Path) -> serde_json::Value {
        let mut v: serde_json::Value =
            serde_json::from_str(&self.summary.to_json(log)).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert("open_loop".into(), true.into());
            o.insert("commands_compared".into(), self.compared.into());
            o.insert("commands_changed".into(), self.changed.into());
            o.insert("mean_command_change".into(), self.mean_change.into());
        }
        v
    }
}

impl fmt::Display for WhatIf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "what-if (open loop: its commands were not flown; observations and tracking are \
             the recorded flight's):"
        )?;
        let mean = self.mean_change.map_or("-".into(), |m| format!("{m:.4}"));
        writeln!(
            f,
            "commands changed: {} of {} ticks, mean |dv| {mean}",
            self.changed, self.compared
        )?;
        write!(f, "{}", self.summary)
    }
}
