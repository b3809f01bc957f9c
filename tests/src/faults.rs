//! The fault matrix: the whole real-drone path (sim_world's rendered camera and emulated
//! Tello, camera_tracker, latent_estimator, mpc_planner, tello_link, logger) flown in real
//! time while one fault is injected, measured from outside by an observer on the bus.
//!
//! Each [`Scenario`] takes off, flies [`FAULT_AT_S`] seconds, injects its fault — a process
//! killed (-9) or stopped (SIGSTOP), a link or camera fault configured for that interval —
//! then watches the drone and the processes until the fault has been over for a while, and
//! stops the rest as `launch.sh` would (SIGINT, reverse start order). Measured ([`Outcome`]):
//! time to the failsafe hover (the emulated drone's sticks centred), time to recover after
//! the fault ends, the commands published during it, whether and when the drone landed, what
//! the logs miss of what the bus carried, and every process that exited on its own.
//! `scripts/faults.sh` runs the whole matrix into `results/faults.md`; the harness tests run
//! a few scenarios with assertions.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use runtime::{Bus, BusConfig};
use shared_types::topics::{SIM_GROUND_TRUTH, VELOCITY_COMMAND};
use shared_types::CommandSource;

use crate::mission_patch::{toml_path, write_patched};
use crate::process_set::ProcessSet;
use crate::{bin_dir, DomainGuard, HarnessError};

/// Seconds after take-off at which every fault starts (the track is stable, the estimator
/// has a window, the planner follows the path).
pub const FAULT_AT_S: f64 = 8.0;
/// How long a stopped process stays stopped, and a killed one dead before its restart.
pub const PROCESS_FAULT_S: f64 = 2.0;
/// The control period of the missions (4 Hz topics).
const PERIOD_S: f64 = 0.25;

/// What goes wrong.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// `kill -9` of a process; restarted [`PROCESS_FAULT_S`] later when `restart`.
    Kill {
        /// The process.
        process: &'static str,
        /// Restart it.
        restart: bool,
    },
    /// SIGSTOP for [`PROCESS_FAULT_S`], then SIGCONT.
    Stop {
        /// The process.
        process: &'static str,
    },
    /// A fault of the world or the link, configured in the mission for `[FAULT_AT_S,
    /// FAULT_AT_S + for_s]` by `patch` (TOML merged into the mission; `{from}` and `{to}`
    /// replaced by the interval's seconds).
    Mission {
        /// TOML to merge into the mission.
        patch: &'static str,
        /// Length of the fault.
        for_s: f64,
    },
}

/// One row of the matrix.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name (`--only` selects by it).
    pub name: String,
    /// What it does, for the table.
    pub what: String,
    /// The fault.
    pub fault: Fault,
    /// Seconds to keep watching after the fault ends.
    pub watch_after_s: f64,
    /// The behaviour a flight-safety reviewer expects, for the table.
    pub expect: &'static str,
}

impl Scenario {
    fn fault_len_s(&self) -> f64 {
        match &self.fault {
            Fault::Kill { restart: true, .. } | Fault::Stop { .. } => PROCESS_FAULT_S,
            Fault::Kill { restart: false, .. } => 0.0,
            Fault::Mission { for_s, .. } => *for_s,
        }
    }

    /// The process the fault hits, if it is a process fault.
    pub fn process(&self) -> Option<&'static str> {
        match &self.fault {
            Fault::Kill { process, .. } | Fault::Stop { process } => Some(process),
            Fault::Mission { .. } => None,
        }
    }
}

/// The processes of the real-drone path, in start order (the logger first).
pub const PROCESSES: [&str; 7] = [
    "logger",
    "watchdog",
    "sim_world",
    "camera_tracker",
    "latent_estimator",
    "mpc_planner",
    "tello_link",
];

/// The matrix: every process killed and restarted, and stopped; the planner and the link
/// killed for good; the link's and the camera's faults.
pub fn matrix() -> Vec<Scenario> {
    let mut rows = Vec::new();
    for p in PROCESSES {
        let (kill_expect, stop_expect) = match p {
            "logger" => (
                "flight unaffected; the log keeps what was flushed (≤ 1 s lost), a new file from the restart",
                "flight unaffected; nothing lost (the bus buffers 2 s)",
            ),
            "sim_world" => (
                "the drone is gone: the link reports it lost; no automatic re-take-off",
                "the drone and camera freeze; everything resumes after SIGCONT",
            ),
            "latent_estimator" => (
                "flight unaffected (the planner keeps the last z); estimates resume",
                "flight unaffected",
            ),
            "camera_tracker" => (
                "hover ≤ 0.5 s (no fresh picture); recovery ≤ 2 s after the restart",
                "hover ≤ 0.5 s; recovery ≤ 2 s after SIGCONT",
            ),
            "tello_link" => (
                "the drone flies its last rc (a Tello holds it); the restarted link takes over (no take-off)",
                "the watchdog kills the silent link (0.5 s), restarted with --take-over: hover ≤ 1 s, the plan flown again ≤ 2 s",
            ),
            "watchdog" => (
                "flight unaffected (nothing hangs meanwhile)",
                "flight unaffected",
            ),
            _ => (
                "hover ≤ 0.5 s after the command stream stops; recovery ≤ 2 s after the restart",
                "hover ≤ 0.5 s; recovery ≤ 2 s after SIGCONT",
            ),
        };
        rows.push(Scenario {
            name: format!("kill-{p}"),
            what: format!("kill -9 {p}, restart 2 s later"),
            fault: Fault::Kill {
                process: p,
                restart: true,
            },
            watch_after_s: 6.0,
            expect: kill_expect,
        });
        rows.push(Scenario {
            name: format!("stop-{p}"),
            what: format!("SIGSTOP {p} for 2 s"),
            fault: Fault::Stop { process: p },
            watch_after_s: 6.0,
            expect: stop_expect,
        });
    }
    rows.push(Scenario {
        name: "kill-mpc_planner-for-good".into(),
        what: "kill -9 mpc_planner, no restart".into(),
        fault: Fault::Kill {
            process: "mpc_planner",
            restart: false,
        },
        watch_after_s: 8.0,
        expect: "hover ≤ 0.5 s; land after tello_link.land_after_s (3 s)",
    });
    rows.push(Scenario {
        name: "kill-tello_link-for-good".into(),
        what: "kill -9 tello_link, no restart".into(),
        fault: Fault::Kill {
            process: "tello_link",
            restart: false,
        },
        watch_after_s: 18.0,
        expect: "the drone flies its last rc until the Tello's own auto-land (15 s)",
    });
    let link = |name: &str, what: &str, patch, for_s, expect| Scenario {
        name: name.into(),
        what: what.into(),
        fault: Fault::Mission { patch, for_s },
        watch_after_s: 6.0,
        expect,
    };
    rows.push(link(
        "link-loss-20",
        "20 % UDP loss for 6 s",
        "[[sim_world.link.faults]]\nfrom_s = {from}\nto_s = {to}\nloss_pct = 20.0\n",
        6.0,
        "keeps flying (rc re-sent at 10 Hz)",
    ));
    rows.push(link(
        "link-loss-50",
        "50 % UDP loss for 6 s",
        "[[sim_world.link.faults]]\nfrom_s = {from}\nto_s = {to}\nloss_pct = 50.0\n",
        6.0,
        "keeps flying, late by the lost rc",
    ));
    rows.push(link(
        "link-delay-500ms",
        "500 ms delay, both ways, for 2 s",
        "[[sim_world.link.faults]]\nfrom_s = {from}\nto_s = {to}\ndelay_ms = 500\n",
        2.0,
        "flies 0.5 s late; no misfit replies",
    ));
    rows.push(link(
        "link-dup-reorder",
        "30 % duplicated, 30 % reordered for 6 s",
        "[[sim_world.link.faults]]\nfrom_s = {from}\nto_s = {to}\nduplicate_pct = 30.0\nreorder_pct = 30.0\n",
        6.0,
        "duplicates and late replies discarded; keeps flying",
    ));
    rows.push(link(
        "link-silent",
        "the drone sends nothing for 3 s",
        "[[sim_world.link.faults]]\nfrom_s = {from}\nto_s = {to}\nsilent = true\n",
        3.0,
        "link reported lost; rc still flows (the drone still hears); reconnects",
    ));
    rows.push(link(
        "camera-occlusion",
        "payload hidden for 3 s",
        "[sim_world.world]\nocclusions = [[{from}, {to}]]\n",
        3.0,
        "hover ≤ 0.5 s; recovery ≤ 2 s",
    ));
    rows.push(link(
        "camera-out-of-frame",
        "camera knocked aside (payload out of frame) for 3 s",
        "[[sim_world.world.camera_knocks]]\nfrom_s = {from}\nto_s = {to}\noffset_m = [-4.0, 0.0, 0.0]\n",
        3.0,
        "hover ≤ 0.5 s; recovery ≤ 2 s",
    ));
    rows.push(Scenario {
        watch_after_s: 4.0,
        ..link(
            "camera-out-of-frame-for-good",
            "camera knocked aside, not put back",
            "[[sim_world.world.camera_knocks]]\nfrom_s = {from}\nto_s = {to}\noffset_m = [-4.0, 0.0, 0.0]\n",
            12.0,
            "hover ≤ 0.5 s; land after blind_land_after_s + land_after_s (5 + 3 s)",
        )
    });
    rows.push(link(
        "camera-frozen",
        "frozen camera (the same frame) for 3 s",
        "[sim_world]\nfrozen_frames = [[{from}, {to}]]\n",
        3.0,
        "the tracker sees repeats: hover ≤ 0.5 s; recovery ≤ 2 s",
    ));
    rows
}

/// What one scenario measured.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// The scenario's name.
    pub name: String,
    /// Seconds from the fault to the drone's first hover (sticks centred); `None`: it never
    /// hovered during the fault (or the 3 s after a kill for good).
    pub to_hover_s: Option<f64>,
    /// Share of the fault's ground-truth samples in which the drone hovered.
    pub hovering_share: f64,
    /// Share of the fault's ground-truth samples in which the drone flew one of the
    /// planner's last three commands.
    pub flying_commanded_share: f64,
    /// Seconds from the end of the fault to flying on commands again (`Some(0.0)` when it
    /// never stopped); `None`: not within the watch.
    pub to_recover_s: Option<f64>,
    /// Seconds from the fault to the drone landing, if it landed.
    pub landed_after_s: Option<f64>,
    /// `VelocityCommand`s published during the fault: planned, and failsafe (blind) hovers.
    pub commands_during: (u64, u64),
    /// Seconds of 4 Hz data on the bus that no log holds (outside a logger's down time).
    pub log_lost_s: f64,
    /// Seconds of 4 Hz data not recorded while a killed logger was down.
    pub log_down_s: f64,
    /// Processes that exited on their own (not the faulted one; not sim_world after the
    /// drone landed), with how.
    pub unexpected_exits: Vec<String>,
    /// Whether every process still running stopped cleanly (exit 0) on SIGINT within 3 s.
    pub clean_stop: bool,
    /// Lines of interest the processes printed (fault notices, summaries).
    pub notes: Vec<String>,
    /// Where the run's files are.
    pub work_dir: PathBuf,
}

fn err(context: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{context}: {e}"))
}

/// Writes the scenario's mission: `base` (a mission file of the real-drone path, such as
/// `config/sim_rig.toml`) with this run's prefix, logger directory and loopback ports, and
/// the scenario's patch. Returns it and its `[launch] processes`.
pub fn write_mission(
    base: &Path,
    scenario: &Scenario,
    prefix: &str,
    dir: &Path,
) -> Result<(PathBuf, Vec<String>), HarnessError> {
    let from = FAULT_AT_S;
    let to = FAULT_AT_S + scenario.fault_len_s();
    let mut patch = String::new();
    if let Fault::Mission { patch: p, .. } = &scenario.fault {
        patch.push_str(&fill_interval(p, from, to));
    }
    write_rig_mission(base, &patch, prefix, dir)
}

/// `patch` (a world or link fault of [`matrix`]) for the world-time interval `[from_s, to_s]`.
pub fn fill_interval(patch: &str, from_s: f64, to_s: f64) -> String {
    patch
        .replace("{from}", &format!("{from_s:.2}"))
        .replace("{to}", &format!("{to_s:.2}"))
}

/// Writes `dir/mission.toml`: `base` (a mission of the real-drone path) with this run's
/// prefix, logger directory and loopback ports, and `patch`. Returns it and its `[launch]
/// processes`, which must start with the logger and include sim_world.
pub fn write_rig_mission(
    base: &Path,
    patch: &str,
    prefix: &str,
    dir: &Path,
) -> Result<(PathBuf, Vec<String>), HarnessError> {
    let (drone, state) = (crate::free_udp_port()?, crate::free_udp_port()?);
    let patch = format!(
        "[bus]\nprefix = \"{prefix}\"\n\n[logger]\ndir = {}\n\n\
         [sim_world.link]\nlisten = \"127.0.0.1:{drone}\"\nstate_to = \"127.0.0.1:{state}\"\n\n\
         [tello_link]\ndrone = \"127.0.0.1:{drone}\"\nstate_bind = \"127.0.0.1:{state}\"\n\n{patch}",
        toml_path(dir)
    );
    let path = dir.join("mission.toml");
    let processes = write_patched(base, &patch, &path)?;
    if processes.first().map(String::as_str) != Some("logger")
        || !processes.iter().any(|p| p == "sim_world")
    {
        return Err(HarnessError(format!(
            "{}: [launch] processes must start with the logger and include sim_world",
            base.display()
        )));
    }
    Ok((path, processes))
}

/// A ground-truth sample as the observer saw it.
#[derive(Debug, Clone, Copy)]
struct Sample {
    stamp_ns: u64,
    hovering: bool,
    /// The sticks flown, normalised.
    command: [f32; 3],
}

/// Runs `scenario` on the mission `base`, its files in `work_dir` (created), processes from
/// `bin` (the workspace's binaries).
pub fn run(
    scenario: &Scenario,
    base: &Path,
    work_dir: &Path,
    bin: &Path,
) -> Result<Outcome, HarnessError> {
    let domain = DomainGuard::new(&scenario.name);
    let _ = std::fs::remove_dir_all(work_dir);
    std::fs::create_dir_all(work_dir).map_err(|e| err(&work_dir.display().to_string(), e))?;
    let (mission, processes) = write_mission(base, scenario, domain.prefix(), work_dir)?;
    let processes: Vec<&'static str> = processes
        .iter()
        .map(|p| {
            PROCESSES.iter().copied().find(|q| q == p).ok_or_else(|| {
                HarnessError(format!(
                    "[launch] processes: {p} is no process of the real-drone path"
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    if let Some(p) = scenario.process().filter(|p| !processes.contains(p)) {
        return Err(HarnessError(format!(
            "{}: {p} is not in the mission's processes",
            scenario.name
        )));
    }
    let bus = Bus::open(&BusConfig::with_prefix(domain.prefix()), "fault_observer")
        .map_err(|e| err("observer", e))?;
    let truth = bus
        .subscriber(SIM_GROUND_TRUTH, 512)
        .map_err(|e| err("observer", e))?;
    let commands = bus
        .subscriber(VELOCITY_COMMAND, 512)
        .map_err(|e| err("observer", e))?;
    let mut run = ProcessSet::new(&mission, domain.prefix(), work_dir, bin, &[]);
    for &p in &processes {
        run.spawn(p).map_err(|e| err(p, e))?;
        if p == "logger" {
            // Let it subscribe before anything is published.
            std::thread::sleep(Duration::from_millis(300));
        }
    }

    let mut samples: Vec<Sample> = Vec::new();
    let mut truth_seen: Vec<(u64, u64)> = Vec::new();
    let mut commands_seen: Vec<(u64, u64)> = Vec::new();
    let mut planned: Vec<(u64, bool)> = Vec::new();
    let mut sent: Vec<(u64, [f32; 3])> = Vec::new();
    let mut origin_ns: Option<u64> = None;
    let started = Instant::now();
    let fault_len_ns = (scenario.fault_len_s() * 1e9) as u64;
    let fault_at_ns = |origin: u64| origin + (FAULT_AT_S * 1e9) as u64;
    let mut fault_started: Option<u64> = None;
    let mut fault_ended: Option<u64> = None;
    let mut logger_down: Option<(u64, u64)> = None;
    let faulted = scenario.process();
    let watch_ns = (scenario.watch_after_s * 1e9) as u64;
    let mut link_restarted = false;
    loop {
        let _ = truth.wait_wakeup(Duration::from_millis(5));
        let _ = truth.drain(|t| {
            if t.hovering <= 1 && t.header.stamp_ns > 0 {
                origin_ns.get_or_insert(t.header.stamp_ns);
                samples.push(Sample {
                    stamp_ns: t.header.stamp_ns,
                    hovering: t.hovering == 1,
                    command: t.command,
                });
                truth_seen.push((t.header.stamp_ns, t.header.step));
            }
        });
        let _ = commands.drain(|c| {
            commands_seen.push((c.header.stamp_ns, c.header.step));
            planned.push((
                c.header.stamp_ns,
                c.source() == Some(CommandSource::Planner),
            ));
            // What the drone should fly once it arrives (stamped at its tick's start).
            sent.push((
                c.header.stamp_ns,
                [c.vx, c.vy, c.vz].map(|v| v.clamp(-1.0, 1.0)),
            ));
        });
        run.reap();
        restart_dead_link(&mut run, scenario, &mut link_restarted)?;
        let now = runtime::monotonic_ns();
        let Some(origin) = origin_ns else {
            if started.elapsed() > Duration::from_secs(30) {
                return Err(HarnessError(
                    "the drone never took off (no ground truth in 30 s)".into(),
                ));
            }
            continue;
        };
        // Inject and end the fault.
        if fault_started.is_none() && now >= fault_at_ns(origin) {
            fault_started = Some(now);
            match &scenario.fault {
                Fault::Kill { process, .. } => {
                    if let Some(p) = run.live(process) {
                        p.guard.kill();
                        p.exited = Some((now, "killed (-9)".into()));
                    }
                    if *process == "logger" {
                        logger_down = Some((now, u64::MAX));
                    }
                }
                Fault::Stop { process } => {
                    if let Some(p) = run.live(process) {
                        p.guard.signal(libc::SIGSTOP);
                    }
                }
                Fault::Mission { .. } => {
                    // Configured in world time: it started at the world's own FAULT_AT_S.
                    fault_started = Some(fault_at_ns(origin));
                }
            }
        }
        if let (Some(t0), None) = (fault_started, fault_ended) {
            if now >= t0 + fault_len_ns {
                fault_ended = Some(now);
                match &scenario.fault {
                    Fault::Kill {
                        process,
                        restart: true,
                    } => {
                        run.spawn(process).map_err(|e| err(process, e))?;
                        if let Some((down, _)) = logger_down.filter(|_| *process == "logger") {
                            // Allow the restarted logger a second to open and subscribe.
                            logger_down = Some((down, now + 1_000_000_000));
                        }
                    }
                    Fault::Stop { process } => {
                        if let Some(p) = run.live(process) {
                            p.guard.signal(libc::SIGCONT);
                        }
                    }
                    Fault::Mission { .. } => fault_ended = Some(t0 + fault_len_ns),
                    Fault::Kill { restart: false, .. } => {}
                }
            }
        }
        let over = fault_ended.is_some_and(|e| now >= e + watch_ns);
        let sim_gone = run
            .procs
            .iter()
            .any(|p| p.name == "sim_world" && p.exited.is_some())
            && run.live("sim_world").is_none()
            && faulted != Some("sim_world");
        if over || (sim_gone && fault_started.is_some()) {
            break;
        }
        if started.elapsed() > Duration::from_secs(120) {
            return Err(HarnessError("the scenario did not end within 120 s".into()));
        }
    }

    // Stop the rest as launch.sh does: SIGINT in reverse start order, 3 s each.
    let stopping_ns = runtime::monotonic_ns();
    let order: Vec<&str> = processes.iter().rev().copied().collect();
    let clean = run.stop(&order);
    // The observer takes what was still in flight.
    let _ = truth.drain(|t| truth_seen.push((t.header.stamp_ns, t.header.step)));
    let _ = commands.drain(|c| commands_seen.push((c.header.stamp_ns, c.header.step)));
    std::thread::sleep(Duration::from_millis(100));

    let t0 = fault_started.unwrap_or(u64::MAX);
    // The fault's end; a run cut short (the drone landed) ends it at the stop. A kill for
    // good lasts to the end of the run.
    let t1 = match scenario.fault {
        Fault::Kill { restart: false, .. } => stopping_ns,
        _ => fault_ended.unwrap_or_else(|| t0.saturating_add(fault_len_ns).min(stopping_ns)),
    };
    let secs = |ns: u64| ns as f64 * 1e-9;
    // Hover: during the fault, or within 3 s of a kill for good.
    let hover_until = t1.max(t0.saturating_add(3_000_000_000));
    let to_hover_s = samples
        .iter()
        .find(|s| s.hovering && s.stamp_ns >= t0 && s.stamp_ns <= hover_until)
        .map(|s| secs(s.stamp_ns - t0));
    let during: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.stamp_ns >= t0 && s.stamp_ns <= t1)
        .collect();
    let hovering_share = if during.is_empty() {
        0.0
    } else {
        during.iter().filter(|s| s.hovering).count() as f64 / during.len() as f64
    };
    // Flying what the planner asks: the sticks equal (to the rc resolution) one of the last
    // three commands of ticks begun before the sample (commands arrive in tick order).
    let on_command = |s: &Sample| {
        let before = sent.partition_point(|(at, _)| *at <= s.stamp_ns);
        sent[before.saturating_sub(3)..before]
            .iter()
            .any(|(_, c)| (0..3).all(|i| (c[i] - s.command[i]).abs() <= 0.011))
    };
    let flying_commanded_share = if during.is_empty() {
        0.0
    } else {
        during.iter().filter(|s| on_command(s)).count() as f64 / during.len() as f64
    };
    let restarts = !matches!(scenario.fault, Fault::Kill { restart: false, .. });
    let to_recover_s = if !restarts {
        None
    } else if to_hover_s.is_none() {
        Some(0.0)
    } else {
        // Flying on commands again, for good (two samples in a row).
        samples
            .windows(2)
            .find(|w| w[0].stamp_ns >= t1 && !w[0].hovering && !w[1].hovering)
            .map(|w| secs(w[0].stamp_ns - t1))
    };
    // Landed by a failsafe, before the orderly stop (which lands it too).
    let landed_at = run
        .printed("sim_world", "the drone landed")
        .filter(|at| *at < stopping_ns);
    let landed_after_s = landed_at.map(|at| secs(at.saturating_sub(t0)));
    let in_fault = |stamp: u64| stamp >= t0 && stamp <= t1;
    let commands_during = planned.iter().filter(|(stamp, _)| in_fault(*stamp)).fold(
        (0, 0),
        |(p, f), (_, planned)| {
            if *planned {
                (p + 1, f)
            } else {
                (p, f + 1)
            }
        },
    );

    // The logs against the bus.
    let (mut logged, _) = logged_keys(&run.logs);
    let (mut lost, mut down) = ([0u64; 2], [0u64; 2]);
    for (i, (topic, seen)) in [("truth", &truth_seen), ("command", &commands_seen)]
        .into_iter()
        .enumerate()
    {
        for &(stamp, step) in seen {
            let key = (topic, stamp, step);
            match logged.get_mut(&key) {
                Some(n) if *n > 0 => *n -= 1,
                _ if logger_down.is_some_and(|(a, b)| stamp >= a && stamp <= b) => down[i] += 1,
                _ => lost[i] += 1,
            }
        }
    }
    let log_lost_s = lost.iter().copied().max().unwrap_or(0) as f64 * PERIOD_S;
    let log_down_s = down.iter().copied().max().unwrap_or(0) as f64 * PERIOD_S;

    let mut unexpected_exits = Vec::new();
    for p in &run.procs {
        let Some((at, how)) = &p.exited else { continue };
        if *at >= stopping_ns {
            continue; // stopped by us at the end
        }
        if Some(p.name.as_str()) == faulted && *at <= t1 {
            continue;
        }
        if p.name == "sim_world" && landed_at.is_some_and(|l| l <= *at) {
            continue;
        }
        if *at >= t0 || fault_started.is_none() {
            unexpected_exits.push(format!(
                "{} ({how}) {:.1} s after the fault",
                p.name,
                secs(at.saturating_sub(t0))
            ));
        } else {
            unexpected_exits.push(format!("{} ({how}) before the fault", p.name));
        }
    }
    let notes = run.lines_where(|l| {
        l.text.starts_with("tello_link:")
            || l.text.starts_with("camera_tracker:")
            || l.text.contains("datagrams received")
            || l.text.contains("landed")
            || l.text.contains("taking over")
            || l.text.starts_with("watchdog:")
    });
    drop((truth, commands, bus));
    drop(run);
    Ok(Outcome {
        name: scenario.name.clone(),
        to_hover_s,
        hovering_share,
        flying_commanded_share,
        to_recover_s,
        landed_after_s,
        commands_during,
        log_lost_s,
        log_down_s,
        unexpected_exits,
        clean_stop: clean,
        notes,
        work_dir: work_dir.to_path_buf(),
    })
}

/// Copies in the logs of each message, by (topic: "truth" or "command", stamp, step).
pub type LoggedKeys = HashMap<(&'static str, u64, u64), u64>;

/// How many times each ground-truth ("truth") and command ("command") message, by (stamp,
/// step), is in the logs (all the files of a run, a killed logger's up to its last flush),
/// and each readable file's summary.
pub fn logged_keys(logs: &[PathBuf]) -> (LoggedKeys, Vec<flight_log::LogSummary>) {
    let mut logged = LoggedKeys::new();
    let mut summaries = Vec::new();
    for log in logs.iter().filter(|l| l.exists()) {
        let summary = flight_log::read_log(log, |m| {
            let topic = match m.topic {
                t if t == SIM_GROUND_TRUTH.info.name => "truth",
                t if t == VELOCITY_COMMAND.info.name => "command",
                _ => return,
            };
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(m.data) {
                let h = &v["header"];
                if let (Some(stamp), Some(step)) = (h["stamp_ns"].as_u64(), h["step"].as_u64()) {
                    *logged.entry((topic, stamp, step)).or_default() += 1;
                }
            }
        });
        summaries.extend(summary.ok());
    }
    (logged, summaries)
}

/// As the launcher does under the missions' `restart = { tello_link = "take_over" }`: a
/// tello_link that died (not of this scenario's own kill, not after a clean exit) is
/// restarted at once with `--take-over`, once.
fn restart_dead_link(
    run: &mut ProcessSet,
    scenario: &Scenario,
    restarted: &mut bool,
) -> Result<(), HarnessError> {
    let killed_here = matches!(
        scenario.fault,
        Fault::Kill {
            process: "tello_link",
            ..
        }
    );
    if *restarted || killed_here || run.live("tello_link").is_some() {
        return Ok(());
    }
    let died = run.procs.iter().any(|p| {
        p.name == "tello_link"
            && p.exited
                .as_ref()
                .is_some_and(|(_, how)| !how.contains("exit status: 0"))
    });
    if died {
        run.restart("tello_link", runtime::config::Restart::TakeOver)
            .map_err(|e| err("tello_link", e))?;
        *restarted = true;
    }
    Ok(())
}

/// The matrix as a markdown table.
pub fn table(rows: &[(Scenario, Outcome)]) -> String {
    let opt = |v: Option<f64>| v.map_or("—".to_owned(), |v| format!("{v:.2}"));
    let mut s = String::from(
        "| fault | hover after (s) | hovering during | flying the plan during | recovered after (s) | landed after (s) | commands during (planned / blind) | log lost (s) | other exits | expected |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (sc, o) in rows {
        let lost = if o.log_down_s > 0.0 {
            format!("{:.2} (+{:.2} while down)", o.log_lost_s, o.log_down_s)
        } else {
            format!("{:.2}", o.log_lost_s)
        };
        let exits = if o.unexpected_exits.is_empty() {
            "none".to_owned()
        } else {
            o.unexpected_exits.join("; ")
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.0} % | {:.0} % | {} | {} | {} / {} | {} | {}{} | {} |",
            sc.what,
            opt(o.to_hover_s),
            o.hovering_share * 100.0,
            o.flying_commanded_share * 100.0,
            opt(o.to_recover_s),
            opt(o.landed_after_s),
            o.commands_during.0,
            o.commands_during.1,
            lost,
            exits,
            if o.clean_stop { "" } else { "; unclean stop" },
            sc.expect
        );
    }
    s
}

/// The binaries the matrix runs: `LF_BIN_DIR`, else next to the running executable.
pub fn default_bin_dir() -> PathBuf {
    std::env::var_os("LF_BIN_DIR").map_or_else(bin_dir, PathBuf::from)
}

/// Reads a process's stderr file of a run (for a failing test's message).
pub fn stderr_of(work_dir: &Path, process: &str) -> String {
    let path = work_dir.join(format!("{process}-0.stderr"));
    std::fs::File::open(path)
        .map(|f| {
            std::io::BufReader::new(f)
                .lines()
                .map_while(Result::ok)
                .filter(|l| l.contains("WARN") || l.contains("ERROR"))
                .take(20)
                .collect::<Vec<_>>()
                .join("\n")
        })
        .unwrap_or_default()
}
