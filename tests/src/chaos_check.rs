//! The chaos run's invariants, checked from what each [`Sortie`] recorded, and its report.
//!
//! - one take-off per sortie (the emulated Tello's count of `takeoff` commands);
//! - whenever the drone flies sticks that no command in force asks for, it hovers within
//!   [`HOVER_BOUND_S`] of the last valid command's deadline — except while the link's
//!   datagrams are late or lost (a Tello's rc carries no deadline: nobody can know);
//! - after every fault followed by [`RECOVERY_QUIET_S`] of quiet: planned commands again
//!   within [`PLANNER_BACK_S`], and the payload back within [`TRACK_PX`] of its waypoint (a
//!   ground-truth sample under it; under the flight's own p90 away from faults where that
//!   is higher, so that no fault is blamed for the flight's own error) within
//!   [`TRACK_BACK_S`];
//! - every ground truth and command the observer saw is in a log, except within the flush
//!   period before a logger's kill until a second after its restart; what else is missing is
//!   no more than the logs' own loss records count;
//! - no process exits on its own (a link the watchdog kills while it is stopped is its job);
//!   every process stops cleanly; nothing of the run is left in /dev/shm.

use std::fmt::Write as _;

use crate::chaos::{ChaosFault, Sortie, TruthSample};
use crate::faults::logged_keys;

/// Hover after the last valid command's deadline, at most, s.
pub const HOVER_BOUND_S: f64 = 0.5;
/// Planned commands again after a fault's end, at most, s.
pub const PLANNER_BACK_S: f64 = 2.0;
/// Back on the path after a fault's end, at most, s.
pub const TRACK_BACK_S: f64 = 3.0;
/// "On the path": the payload this close to its waypoint, px.
pub const TRACK_PX: f32 = 15.0;
/// A fault followed by this much quiet has its recovery checked, s.
pub const RECOVERY_QUIET_S: f64 = 3.0;
/// Sticks equal a command to the rc resolution.
const STICK_TOLERANCE: f32 = 0.011;

/// One fault's figures.
#[derive(Debug, Clone)]
pub struct FaultFigures {
    /// The sortie.
    pub sortie: usize,
    /// Seconds after take-off.
    pub at_s: f64,
    /// Its length as applied, s.
    pub for_s: f64,
    /// What.
    pub fault: ChaosFault,
    /// Whether its recovery was checked (quiet long enough after it).
    pub checked: bool,
    /// Planned commands again, s after its end.
    pub planner_back_s: Option<f64>,
    /// On the path again, s after its end.
    pub tracking_back_s: Option<f64>,
}

/// What the run showed.
#[derive(Debug, Clone, Default)]
pub struct Verdict {
    /// Seconds flown.
    pub seconds: f64,
    /// Sorties.
    pub sorties: usize,
    /// Every fault.
    pub faults: Vec<FaultFigures>,
    /// Every invariant broken, said plainly.
    pub violations: Vec<String>,
    /// The longest the drone flew sticks no valid command asked for, s.
    pub worst_hover_s: f64,
    /// The longest to planned commands after a checked fault, s.
    pub worst_planner_back_s: f64,
    /// The longest back on the path after a checked fault, s.
    pub worst_recovery_s: f64,
    /// Take-offs of every sortie.
    pub takeoffs: Vec<Option<u64>>,
    /// Observed messages no log holds, outside the logger kills' allowance.
    pub unlogged: u64,
    /// The logs' own count of what they lack (their loss records).
    pub counted: u64,
    /// Publisher instances the logs never heard (counted in `counted`).
    pub unheard_publishers: u64,
    /// Observed messages missing within a logger kill's allowance.
    pub unlogged_at_logger_kills: u64,
    /// Processes that exited on their own, expected ones (the watchdog's) excluded.
    pub unexpected_exits: Vec<String>,
    /// Links the watchdog killed while stopped.
    pub watchdog_kills: usize,
    /// Tracking error away from faults (more than 3 s after each), px: the flight's own.
    pub quiet_errors_px: Vec<f32>,
    /// "Back on the path": under this, px ([`TRACK_PX`], or a sortie's own p90 away from
    /// faults where higher; the largest of the sorties').
    pub track_bound_px: f32,
}

impl Verdict {
    /// Median and 90th percentile of the tracking error away from faults, px.
    pub fn quiet_error_px(&self) -> Option<(f32, f32)> {
        let mut e = self.quiet_errors_px.clone();
        if e.is_empty() {
            return None;
        }
        e.sort_by(f32::total_cmp);
        let at = |q: f64| e[((e.len() - 1) as f64 * q).round() as usize];
        Some((at(0.5), at(0.9)))
    }
}

/// Checks every sortie.
pub fn check(sorties: &[Sortie]) -> Verdict {
    let mut v = Verdict {
        sorties: sorties.len(),
        ..Verdict::default()
    };
    for s in sorties {
        v.seconds += s.seconds;
        check_sortie(s, &mut v);
    }
    v
}

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

fn check_sortie(s: &Sortie, v: &mut Verdict) {
    let tag = format!("sortie {}", s.index);
    v.takeoffs.push(s.takeoffs);
    if s.takeoffs != Some(1) {
        v.violations
            .push(format!("{tag}: take-offs {:?}, not one", s.takeoffs));
    }
    check_hover(s, v, &tag);
    check_recovery(s, v);
    check_log(s, v, &tag);
    for (name, at, how, expected) in &s.exits {
        if *expected {
            v.watchdog_kills += 1;
        } else {
            let what = format!(
                "{tag}: {name} exited on its own ({how}) {:.1} s after take-off",
                secs(at.saturating_sub(s.origin_ns))
            );
            v.unexpected_exits.push(what.clone());
            v.violations.push(what);
        }
    }
    if !s.clean_stop {
        v.violations
            .push(format!("{tag}: a process did not stop cleanly on SIGINT"));
    }
    if !s.leftovers.is_empty() {
        v.violations
            .push(format!("{tag}: left behind {:?}", s.leftovers));
    }
}

/// Runs of samples in which the drone flew sticks no command in force asked for.
fn check_hover(s: &Sortie, v: &mut Verdict, tag: &str) {
    // Late or lost datagrams: nobody can know.
    let exempted: Vec<(u64, u64)> = s
        .faults
        .iter()
        .filter(|f| matches!(f.planned.fault, ChaosFault::World(w) if w.late_rc))
        .map(|f| (f.start_ns, f.end_ns + (HOVER_BOUND_S * 1e9) as u64))
        .collect();
    let exempt = |t: u64| exempted.iter().any(|&(a, b)| t >= a && t <= b);
    let cmds = &s.commands;
    let supported = |t: &TruthSample| {
        let upto = cmds.partition_point(|c| c.stamp_ns <= t.stamp_ns);
        t.hovering
            || cmds[..upto].iter().rev().take(8).any(|c| {
                t.stamp_ns <= c.deadline_ns
                    && (0..3).all(|i| (c.v[i] - t.sticks[i]).abs() <= STICK_TOLERANCE)
            })
    };
    // When the command whose sticks the drone flies at `t` stopped being valid (`t` when
    // no command asked for them).
    let expired_at = |t: &TruthSample| {
        let upto = cmds.partition_point(|c| c.stamp_ns <= t.stamp_ns);
        cmds[..upto]
            .iter()
            .filter(|c| (0..3).all(|i| (c.v[i] - t.sticks[i]).abs() <= STICK_TOLERANCE))
            .map(|c| c.deadline_ns)
            .max()
            .unwrap_or(t.stamp_ns)
            .min(t.stamp_ns)
    };
    let mut open: Option<u64> = None;
    let close = |from: u64, to: u64, v: &mut Verdict| {
        let len = secs(to.saturating_sub(from));
        v.worst_hover_s = v.worst_hover_s.max(len);
        if len > HOVER_BOUND_S {
            v.violations.push(format!(
                "{tag}: flew without a valid command for {len:.2} s from {:.1} s after take-off",
                secs(from.saturating_sub(s.origin_ns))
            ));
        }
    };
    for t in s.truth.iter().filter(|t| t.stamp_ns < s.stop_ns) {
        if exempt(t.stamp_ns) {
            open = None;
            continue;
        }
        match (supported(t), open) {
            (false, None) => open = Some(expired_at(t)),
            (true, Some(from)) => {
                close(from, t.stamp_ns, v);
                open = None;
            }
            _ => {}
        }
    }
    if let Some(from) = open {
        close(from, s.stop_ns, v);
    }
}

/// The payload's distance from its waypoint at each ground-truth sample (`None` before the
/// path started).
fn tracking_errors(s: &Sortie) -> Vec<(u64, Option<f32>)> {
    s.truth
        .iter()
        .map(|t| {
            let upto = s.waypoints.partition_point(|w| w.stamp_ns <= t.stamp_ns);
            let err = upto
                .checked_sub(1)
                .and_then(|i| s.waypoints[i].target_px)
                .map(|w| (t.payload_px[0] - w[0]).hypot(t.payload_px[1] - w[1]));
            (t.stamp_ns, err)
        })
        .collect()
}

fn check_recovery(s: &Sortie, v: &mut Verdict) {
    let errors = tracking_errors(s);
    // Away from faults: from the first fault on, outside every fault and the 3 s after it.
    let quiet_from = s.faults.first().map_or(s.origin_ns, |f| f.start_ns);
    let disturbed = |t: u64| {
        t < quiet_from
            || s.faults
                .iter()
                .any(|f| t >= f.start_ns && t <= f.end_ns + (RECOVERY_QUIET_S * 1e9) as u64)
    };
    let mut quiet: Vec<f32> = errors
        .iter()
        .filter(|(t, _)| !disturbed(*t) && *t < s.stop_ns)
        .filter_map(|(_, e)| *e)
        .collect();
    quiet.sort_by(f32::total_cmp);
    let bound_px = quiet
        .get((quiet.len() as f64 * 0.9) as usize)
        .map_or(TRACK_PX, |p90| p90.max(TRACK_PX));
    v.track_bound_px = v.track_bound_px.max(bound_px);
    v.quiet_errors_px.extend(quiet);
    for (i, f) in s.faults.iter().enumerate() {
        let next = s.faults.get(i + 1).map_or(s.stop_ns, |n| n.start_ns);
        let checked = next.saturating_sub(f.end_ns) as f64 * 1e-9 >= RECOVERY_QUIET_S;
        let planner_back_s = s
            .commands
            .iter()
            .find(|c| c.planned && c.stamp_ns >= f.end_ns && c.stamp_ns < next)
            .map(|c| secs(c.stamp_ns - f.end_ns));
        // Back on the path: the first sample under the bound (before the next fault): 15 px,
        // or the flight's own p90 away from faults where that is higher (else a fault would
        // be blamed for the flight's own error).
        let tracking_back_s = errors
            .iter()
            .find(|(t, e)| *t >= f.end_ns && *t < next && e.is_some_and(|e| e < bound_px))
            .map(|(t, _)| secs(t - f.end_ns));
        let fig = FaultFigures {
            sortie: s.index,
            at_s: secs(f.start_ns.saturating_sub(s.origin_ns)),
            for_s: secs(f.end_ns.saturating_sub(f.start_ns)),
            fault: f.planned.fault,
            checked,
            planner_back_s,
            tracking_back_s,
        };
        if checked {
            judge_recovery(&fig, v);
        }
        v.faults.push(fig);
    }
}

fn judge_recovery(f: &FaultFigures, v: &mut Verdict) {
    let what = format!(
        "sortie {}: {} at {:.1} s for {:.1} s",
        f.sortie, f.fault, f.at_s, f.for_s
    );
    match f.planner_back_s {
        Some(b) if b <= PLANNER_BACK_S => v.worst_planner_back_s = v.worst_planner_back_s.max(b),
        other => v.violations.push(format!(
            "{what}: planned commands back after {}",
            other.map_or("never (before the next fault)".into(), |b| format!(
                "{b:.2} s"
            ))
        )),
    }
    match f.tracking_back_s {
        Some(b) if b <= TRACK_BACK_S => v.worst_recovery_s = v.worst_recovery_s.max(b),
        other => {
            if let Some(b) = other {
                v.worst_recovery_s = v.worst_recovery_s.max(b);
            }
            v.violations.push(format!(
                "{what}: back on the path after {}",
                other.map_or("never (before the next fault)".into(), |b| format!(
                    "{b:.2} s"
                ))
            ));
        }
    }
}

fn check_log(s: &Sortie, v: &mut Verdict, tag: &str) {
    if s.logs.is_empty() {
        return; // no logger flew (a mission of the real-drone path always has one)
    }
    let (mut logged, summaries) = logged_keys(&s.logs);
    let flush_ns = (s.flush_period_s * 1e9) as u64;
    let allowance: Vec<(u64, u64)> = s
        .faults
        .iter()
        .filter(|f| f.planned.fault == ChaosFault::Kill("logger"))
        .map(|f| {
            (
                f.start_ns.saturating_sub(flush_ns),
                f.end_ns + 1_000_000_000,
            )
        })
        .collect();
    let allowed = |t: u64| allowance.iter().any(|&(a, b)| t >= a && t <= b);
    let seen = s
        .truth
        .iter()
        .map(|t| ("truth", t.stamp_ns, t.step))
        .chain(s.commands.iter().map(|c| ("command", c.stamp_ns, c.step)));
    let mut unlogged = 0;
    for key in seen {
        match logged.get_mut(&key) {
            Some(n) if *n > 0 => *n -= 1,
            _ if allowed(key.1) => v.unlogged_at_logger_kills += 1,
            _ => unlogged += 1,
        }
    }
    let mut counted = 0;
    for summary in &summaries {
        let Some(loss) = summary.metadata.get(flight_log::LOSS_METADATA) else {
            continue; // a killed logger's file: its loss is the allowance
        };
        let n = |k: &str| loss.get(k).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        counted += n(shared_types::topics::SIM_GROUND_TRUTH.info.name)
            + n(shared_types::topics::VELOCITY_COMMAND.info.name);
        v.unheard_publishers += n(flight_log::LOSS_UNHEARD_PUBLISHERS);
    }
    if unlogged > counted {
        v.violations.push(format!(
            "{tag}: {unlogged} observed messages in no log, but the logs count {counted} lost"
        ));
    }
    v.unlogged += unlogged;
    v.counted += counted;
}

/// The BENCH line.
pub fn bench_line(v: &Verdict) -> String {
    format!(
        "BENCH chaos faults={} violations={} worst_hover_s={:.2} worst_recovery_s={:.2}",
        v.faults.len(),
        v.violations.len(),
        v.worst_hover_s,
        v.worst_recovery_s
    )
}

fn kind(f: &ChaosFault) -> String {
    match f {
        ChaosFault::Kill(p) => format!("kill {p}"),
        ChaosFault::Stop(p) => format!("stop {p}"),
        ChaosFault::World(w) => w.name.to_owned(),
    }
}

/// The report: figures, violations, per fault kind, the timeline; `command` is what ran it.
pub fn markdown(v: &Verdict, command: &str) -> String {
    let opt = |x: Option<f64>| x.map_or("—".to_owned(), |x| format!("{x:.2}"));
    let mut s = format!(
        "# Chaos run\n\n`{command}`: the real-drone path (config/sim_rig.toml) in real time, {:.0} s in {} sortie(s), \
         seeded faults one after another (kill -9 and restart, SIGSTOP/SIGCONT, the fault matrix's link and camera faults). \
         Written by `harness::chaos_check`.\n\n| figure | value | bound |\n|---|---|---|\n",
        v.seconds, v.sorties
    );
    let checked = v.faults.iter().filter(|f| f.checked).count();
    let rows = [
        ("faults", format!("{} ({} with {RECOVERY_QUIET_S} s of quiet after them: recovery checked)", v.faults.len(), checked), String::new()),
        ("violations", v.violations.len().to_string(), "0".into()),
        ("take-offs per sortie", format!("{:?}", v.takeoffs), "1".into()),
        ("worst time flying without a valid command (from its deadline to the hover)", format!("{:.2} s", v.worst_hover_s), format!("≤ {HOVER_BOUND_S} s")),
        ("worst planned commands back after a fault", format!("{:.2} s", v.worst_planner_back_s), format!("≤ {PLANNER_BACK_S} s")),
        ("worst back on the path after a fault (a sample under the bound below)", format!("{:.2} s", v.worst_recovery_s), format!("≤ {TRACK_BACK_S} s")),
        ("on the path: within", format!("{:.1} px", v.track_bound_px), format!("{TRACK_PX} px, or the flight's own p90 away from faults if higher")),
        ("tracking error away from faults (median / p90; the flight's own)", v.quiet_error_px().map_or("—".into(), |(m, p)| format!("{m:.1} / {p:.1} px")), String::new()),
        ("observed messages in no log (truth, commands), outside logger kills", v.unlogged.to_string(), format!("≤ counted lost: {}", v.counted)),
        ("publisher instances the logs never heard (counted)", v.unheard_publishers.to_string(), String::new()),
        ("observed messages missing at logger kills (the flush period before, until 1 s after the restart)", v.unlogged_at_logger_kills.to_string(), "allowed".into()),
        ("links killed by the watchdog while stopped (restarted with --take-over)", v.watchdog_kills.to_string(), String::new()),
        ("unexpected exits", v.unexpected_exits.len().to_string(), "0".into()),
    ];
    for (what, value, bound) in rows {
        let _ = writeln!(s, "| {what} | {value} | {bound} |");
    }
    s.push_str("\n## Violations\n\n");
    if v.violations.is_empty() {
        s.push_str("None.\n");
    }
    for x in &v.violations {
        let _ = writeln!(s, "- {x}");
    }
    s.push_str("\n## Per kind of fault (recovery over the checked ones)\n\n| fault | n | checked | worst planner back (s) | worst back on the path (s) |\n|---|---|---|---|---|\n");
    let mut kinds: Vec<String> = v.faults.iter().map(|f| kind(&f.fault)).collect();
    kinds.sort();
    kinds.dedup();
    for k in kinds {
        let of: Vec<&FaultFigures> = v.faults.iter().filter(|f| kind(&f.fault) == k).collect();
        let worst = |g: fn(&FaultFigures) -> Option<f64>| {
            of.iter()
                .filter(|f| f.checked)
                .filter_map(|f| g(f))
                .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
        };
        let _ = writeln!(
            s,
            "| {k} | {} | {} | {} | {} |",
            of.len(),
            of.iter().filter(|f| f.checked).count(),
            opt(worst(|f| f.planner_back_s)),
            opt(worst(|f| f.tracking_back_s))
        );
    }
    s.push_str("\n## Timeline\n\n| sortie | at (s) | fault | for (s) | checked | planner back (s) | back on the path (s) |\n|---|---|---|---|---|---|---|\n");
    for f in &v.faults {
        let _ = writeln!(
            s,
            "| {} | {:.1} | {} | {:.2} | {} | {} | {} |",
            f.sortie,
            f.at_s,
            f.fault,
            f.for_s,
            if f.checked { "yes" } else { "no" },
            opt(f.planner_back_s),
            opt(f.tracking_back_s)
        );
    }
    let _ = writeln!(s, "\n{}", bench_line(v));
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::chaos::{Applied, CommandSample, Planned, WaypointSample, WORLD_FAULTS};

    const S: u64 = 1_000_000_000;

    /// A sortie flying command `c` of tick k (k × 0.25 s, valid 0.45 s) at each tick, the
    /// payload on its waypoint; `fly(t, k)` says which tick's sticks the drone flies at
    /// sample t (None: hovering).
    fn sortie(ticks: u64, fly: impl Fn(u64) -> Option<u64>) -> Sortie {
        let period = S / 4;
        let v = |k: u64| [0.1 + k as f32 * 0.05, 0.0, 0.0];
        let commands = (0..ticks)
            .map(|k| CommandSample {
                stamp_ns: k * period,
                step: k,
                deadline_ns: k * period + 450_000_000,
                planned: true,
                v: v(k),
            })
            .collect();
        let truth = (0..ticks * 2)
            .map(|i| {
                let t = i * period / 2 + 10_000_000;
                let k = fly(t);
                crate::chaos::TruthSample {
                    stamp_ns: t,
                    step: i,
                    hovering: k.is_none(),
                    sticks: k.map_or([0.0; 3], v),
                    payload_px: [320.0, 240.0],
                }
            })
            .collect();
        let waypoints = (0..ticks)
            .map(|k| WaypointSample {
                stamp_ns: k * period,
                target_px: Some([320.0, 240.0]),
            })
            .collect();
        Sortie {
            index: 0,
            seed: 1,
            seconds: ticks as f64 / 4.0,
            faults: Vec::new(),
            origin_ns: 0,
            stop_ns: ticks * period,
            truth,
            commands,
            waypoints,
            logs: Vec::new(),
            flush_period_s: 1.0,
            takeoffs: Some(1),
            exits: Vec::new(),
            clean_stop: true,
            leftovers: Vec::new(),
        }
    }

    #[test]
    fn flying_the_current_command_or_hovering_breaks_nothing() {
        let s = sortie(40, |t| {
            let k = t / (S / 4);
            (!(10..14).contains(&k)).then_some(k)
        });
        let v = check(&[s]);
        assert!(v.violations.is_empty(), "{:?}", v.violations);
        assert_eq!(v.worst_hover_s, 0.0);
    }

    #[test]
    fn a_stale_command_flown_past_the_bound_is_a_violation_and_measured() {
        // The link froze at tick 10: the drone flies its sticks on; the hover comes 1 s
        // after that command's deadline (10 × 0.25 + 0.45 = 2.95 s).
        let s = sortie(40, |t| match t / (S / 4) {
            k if k < 10 => Some(k),
            _ if t < 3_950_000_000 => Some(10),
            _ => None,
        });
        let v = check(&[s]);
        assert!((v.worst_hover_s - 1.0).abs() < 0.13, "{}", v.worst_hover_s);
        assert_eq!(v.violations.len(), 1, "{:?}", v.violations);
        // The same while the link's datagrams are late is nobody's to know: exempt.
        let mut s = sortie(40, |t| match t / (S / 4) {
            k if k < 10 => Some(k),
            _ if t < 3_950_000_000 => Some(10),
            _ => None,
        });
        s.faults.push(Applied {
            planned: Planned {
                at_s: 2.5,
                for_s: 1.5,
                fault: ChaosFault::World(WORLD_FAULTS[2]),
            },
            start_ns: 2_500_000_000,
            end_ns: 4_000_000_000,
        });
        let v = check(&[s]);
        assert_eq!(v.worst_hover_s, 0.0, "{:?}", v.violations);
    }

    #[test]
    fn a_second_take_off_and_a_process_exiting_on_its_own_are_violations() {
        let mut s = sortie(8, |t| Some(t / (S / 4)));
        s.takeoffs = Some(2);
        s.exits
            .push(("camera_tracker".into(), S, "exit status: 1".into(), false));
        s.exits
            .push(("tello_link".into(), S, "signal: 9".into(), true));
        let v = check(&[s]);
        assert_eq!(v.violations.len(), 2, "{:?}", v.violations);
        assert_eq!(v.watchdog_kills, 1);
    }

    #[test]
    fn recovery_is_timed_from_the_fault_end_to_the_first_sample_back_on_the_path() {
        let fault = |end_s: f64| Applied {
            planned: Planned {
                at_s: 4.0,
                for_s: end_s - 4.0,
                fault: ChaosFault::Kill("mpc_planner"),
            },
            start_ns: 4 * S,
            end_ns: (end_s * 1e9) as u64,
        };
        let off = |s: &mut Sortie, from_s: f64, to_s: f64| {
            for t in &mut s.truth {
                let at = t.stamp_ns as f64 * 1e-9;
                if at >= from_s && at < to_s {
                    t.payload_px[0] += 40.0;
                }
            }
        };
        let mut s = sortie(60, |t| Some(t / (S / 4)));
        s.faults.push(fault(5.0));
        off(&mut s, 4.0, 6.0);
        let v = check(&[s]);
        assert!(v.violations.is_empty(), "{:?}", v.violations);
        assert!(
            (v.worst_recovery_s - 1.0).abs() < 0.05,
            "{}",
            v.worst_recovery_s
        );
        assert_eq!(v.track_bound_px, TRACK_PX);
        let mut s = sortie(60, |t| Some(t / (S / 4)));
        s.faults.push(fault(5.0));
        off(&mut s, 4.0, 9.0);
        let v = check(&[s]);
        assert_eq!(v.violations.len(), 1, "{:?}", v.violations);
    }
}
