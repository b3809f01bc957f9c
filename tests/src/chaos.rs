//! The chaos run: the real-drone path (`config/sim_rig.toml`) flown in real time while a
//! seeded schedule of faults hits every process (but sim_world, the drone and camera
//! themselves) and the world — kill -9 and restart, SIGSTOP and SIGCONT, and the fault
//! matrix's link and camera faults — one after another with short quiet gaps, then checked for the invariants of [`crate::chaos_check`] from the logs, an
//! observer on the bus and the process table.
//!
//! A long run is flown as sorties of at most [`SORTIE_MAX_S`] (the emulated battery lasts
//! about 12 minutes of motor time and the link lands at 20 %), each a fresh process set with
//! its own take-off, prefix and schedule. `scripts/chaos.sh [--seconds S] [--seed N]`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::config::Restart;
use runtime::{Bus, BusConfig};
use shared_types::topics::{SIM_GROUND_TRUTH, VELOCITY_COMMAND, WAYPOINTS};
use shared_types::CommandSource;

use crate::faults::{fill_interval, write_rig_mission, PROCESSES};
use crate::process_set::ProcessSet;
use crate::{DomainGuard, HarnessError};

/// The longest sortie: well inside the emulated battery (the link lands at 20 %, after
/// about 9.6 minutes of motor time).
pub const SORTIE_MAX_S: f64 = 450.0;
/// Seconds after take-off before the first fault (the track is stable).
pub const WARMUP_S: f64 = 8.0;
/// Quiet seconds at the end of each sortie, after its last fault.
pub const QUIET_END_S: f64 = 10.0;
/// Shortest and longest stop of a process, seconds (as the run that found issue 17's defects).
const STOP_S: (f64, f64) = (0.3, 3.0);
/// Shortest and longest time a killed process stays dead before its restart, seconds: a
/// supervisor's restart delay, inside the link's patience (`land_after_s`, 3 s without a
/// valid command lands the drone — by design, the fault matrix's "planner killed for good").
const DEAD_S: (f64, f64) = (0.3, 2.0);
/// Shortest and longest world fault, seconds.
const WORLD_FAULT_S: (f64, f64) = (1.0, 4.0);
/// Shortest and longest quiet gap after a fault, seconds.
const GAP_S: (f64, f64) = (1.0, 5.0);

/// A fault of the world or the link, from the fault matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorldFault {
    /// The matrix row's name.
    pub name: &'static str,
    /// Where it is configured.
    pub place: Place,
    /// For a link fault, its keys.
    pub keys: &'static str,
    /// Whether the drone then flies commands after their deadline without anyone able to
    /// know (a Tello's rc carries no deadline): late or lost datagrams.
    pub late_rc: bool,
}

/// Where a world fault is configured in the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// `[[sim_world.link.faults]]`.
    Link,
    /// `[sim_world.world] occlusions`.
    Occlusion,
    /// `[[sim_world.world.camera_knocks]]` (payload out of frame).
    Knock,
    /// `[sim_world] frozen_frames`.
    Frozen,
}

/// The world faults the schedule draws from (the fault matrix's rows).
pub const WORLD_FAULTS: [WorldFault; 8] = [
    link("link-loss-20", "loss_pct = 20.0", true),
    link("link-loss-50", "loss_pct = 50.0", true),
    link("link-delay-500ms", "delay_ms = 500", true),
    link(
        "link-dup-reorder",
        "duplicate_pct = 30.0\nreorder_pct = 30.0",
        true,
    ),
    link("link-silent", "silent = true", false),
    camera("camera-occlusion", Place::Occlusion),
    camera("camera-out-of-frame", Place::Knock),
    camera("camera-frozen", Place::Frozen),
];

const fn link(name: &'static str, keys: &'static str, late_rc: bool) -> WorldFault {
    WorldFault {
        name,
        place: Place::Link,
        keys,
        late_rc,
    }
}

const fn camera(name: &'static str, place: Place) -> WorldFault {
    WorldFault {
        name,
        place,
        keys: "",
        late_rc: false,
    }
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChaosFault {
    /// kill -9, restarted at the fault's end (tello_link with `--take-over`).
    Kill(&'static str),
    /// SIGSTOP, SIGCONT at the fault's end.
    Stop(&'static str),
    /// A world or link fault, configured in the mission in world time.
    World(WorldFault),
}

impl std::fmt::Display for ChaosFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Kill(p) => write!(f, "kill {p}"),
            Self::Stop(p) => write!(f, "stop {p}"),
            Self::World(w) => f.write_str(w.name),
        }
    }
}

/// One fault of the schedule, in seconds after take-off (world time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Planned {
    /// When it starts.
    pub at_s: f64,
    /// How long it lasts.
    pub for_s: f64,
    /// What.
    pub fault: ChaosFault,
}

/// The seeded schedule of a sortie of `sortie_s` seconds on `processes`: faults one after
/// another from [`WARMUP_S`], a quiet gap after each, none in the last [`QUIET_END_S`]. Four
/// in ten kill and restart a process (the link at once, as the launcher does), four in ten
/// stop one, two in ten are world faults. sim_world is no target: it is the drone and the
/// camera, whose faults are the world faults (its kill is the drone vanishing; stopped, its
/// emulated drone flies the whole stopped time blind on its last sticks in one step at
/// SIGCONT, which no real drone does).
pub fn schedule(seed: u64, sortie_s: f64, processes: &[&'static str]) -> Vec<Planned> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let hit: Vec<&'static str> = processes
        .iter()
        .copied()
        .filter(|p| *p != "sim_world")
        .collect();
    let mut out = Vec::new();
    let mut t = WARMUP_S;
    loop {
        let draw = rng.random_range(0..10);
        let (fault, span) = match draw {
            0..4 => (
                ChaosFault::Kill(hit[rng.random_range(0..hit.len())]),
                DEAD_S,
            ),
            4..8 => (
                ChaosFault::Stop(hit[rng.random_range(0..hit.len())]),
                STOP_S,
            ),
            _ => (
                ChaosFault::World(WORLD_FAULTS[rng.random_range(0..WORLD_FAULTS.len())]),
                WORLD_FAULT_S,
            ),
        };
        let mut for_s = rng.random_range(span.0..span.1);
        if fault == ChaosFault::Kill("tello_link") {
            // The launcher restarts a dead link at once (launch.sh; nothing else can talk
            // to the drone, which meanwhile flies its last rc).
            for_s = 0.0;
        }
        if t + for_s > sortie_s - QUIET_END_S {
            return out;
        }
        out.push(Planned {
            at_s: t,
            for_s,
            fault,
        });
        t += for_s + rng.random_range(GAP_S.0..GAP_S.1);
    }
}

/// The mission patch of a schedule's world faults (and the sortie's length).
pub fn world_patch(plan: &[Planned], sortie_s: f64) -> String {
    let of = |place: Place| {
        plan.iter().filter_map(move |p| match p.fault {
            ChaosFault::World(w) if w.place == place => Some((p.at_s, p.at_s + p.for_s, w)),
            _ => None,
        })
    };
    let pairs = |place| {
        of(place)
            .map(|(a, b, _)| format!("[{a:.2}, {b:.2}]"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut s = format!(
        "[sim_world]\nduration_s = {:.1}\nfrozen_frames = [{}]\n\n[sim_world.world]\nocclusions = [{}]\n\n",
        sortie_s + 60.0,
        pairs(Place::Frozen),
        pairs(Place::Occlusion)
    );
    for (a, b, _) in of(Place::Knock) {
        s.push_str(&fill_interval(
            "[[sim_world.world.camera_knocks]]\nfrom_s = {from}\nto_s = {to}\noffset_m = [-4.0, 0.0, 0.0]\n\n",
            a,
            b,
        ));
    }
    for (a, b, w) in of(Place::Link) {
        s.push_str(&fill_interval(
            &format!(
                "[[sim_world.link.faults]]\nfrom_s = {{from}}\nto_s = {{to}}\n{}\n\n",
                w.keys
            ),
            a,
            b,
        ));
    }
    s
}

/// A fault as it happened (monotonic ns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// The plan.
    pub planned: Planned,
    /// When it began.
    pub start_ns: u64,
    /// When it ended (the restart, the SIGCONT, the world fault's end).
    pub end_ns: u64,
}

/// A ground-truth sample as the observer saw it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TruthSample {
    /// Its stamp, monotonic ns.
    pub stamp_ns: u64,
    /// Step, for matching the logs.
    pub step: u64,
    /// The failsafe hover (sticks centred).
    pub hovering: bool,
    /// The sticks flown, normalised.
    pub sticks: [f32; 3],
    /// The payload in the image, noise-free, px.
    pub payload_px: [f32; 2],
}

/// A command as the observer saw it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CommandSample {
    /// Its stamp (its tick's start), monotonic ns.
    pub stamp_ns: u64,
    /// Step, for matching the logs.
    pub step: u64,
    /// Valid until, monotonic ns.
    pub deadline_ns: u64,
    /// Planned (not a failsafe hover).
    pub planned: bool,
    /// Normalised velocity, clamped to the rc range.
    pub v: [f32; 3],
}

/// The current waypoint as the planner published it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WaypointSample {
    /// Its stamp, monotonic ns.
    pub stamp_ns: u64,
    /// Target u, v, px; `None` before the path started.
    pub target_px: Option<[f32; 2]>,
}

/// Everything one sortie recorded, for [`crate::chaos_check`].
#[derive(Debug)]
pub struct Sortie {
    /// Its index in the run.
    pub index: usize,
    /// Its seed.
    pub seed: u64,
    /// Seconds flown.
    pub seconds: f64,
    /// The faults as applied.
    pub faults: Vec<Applied>,
    /// Take-off (the first ground truth), monotonic ns.
    pub origin_ns: u64,
    /// When the orderly stop began.
    pub stop_ns: u64,
    /// The observer's view.
    pub truth: Vec<TruthSample>,
    /// The observer's view.
    pub commands: Vec<CommandSample>,
    /// The observer's view.
    pub waypoints: Vec<WaypointSample>,
    /// The run's log files, one per logger instance.
    pub logs: Vec<PathBuf>,
    /// The logger's flush period, s.
    pub flush_period_s: f64,
    /// `take-offs` from sim_world's summary line.
    pub takeoffs: Option<u64>,
    /// Processes that exited on their own, with when and how; `expected` for a link the
    /// watchdog killed while it was stopped.
    pub exits: Vec<(String, u64, String, bool)>,
    /// Whether every process stopped cleanly on SIGINT at the end.
    pub clean_stop: bool,
    /// Files of the prefix left after the stop.
    pub leftovers: Vec<PathBuf>,
}

fn err(context: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{context}: {e}"))
}

/// Where and what to fly.
#[derive(Debug, Clone)]
pub struct ChaosPlan {
    /// The mission of the real-drone path (`config/sim_rig.toml`).
    pub mission: PathBuf,
    /// Seconds in all.
    pub seconds: f64,
    /// Seed of the first sortie's schedule (sortie i: seed + i).
    pub seed: u64,
    /// Each sortie's files go in `work_dir/sortie-N`.
    pub work_dir: PathBuf,
    /// The built binaries.
    pub bin: PathBuf,
}

/// Flies every sortie of `plan`.
pub fn run(plan: &ChaosPlan) -> Result<Vec<Sortie>, HarnessError> {
    let n = (plan.seconds / SORTIE_MAX_S).ceil().max(1.0) as usize;
    let each_s = plan.seconds / n as f64;
    (0..n)
        .map(|i| {
            let seed = plan.seed + i as u64;
            let dir = plan.work_dir.join(format!("sortie-{i}"));
            eprintln!("chaos: sortie {} of {n}, {each_s:.0} s, seed {seed}", i + 1);
            fly_sortie(i, seed, each_s, &plan.mission, &dir, &plan.bin)
        })
        .collect()
}

/// The observer's subscriptions and what it has seen.
struct Observer {
    truth: runtime::Subscriber<shared_types::SimGroundTruth>,
    commands: runtime::Subscriber<shared_types::VelocityCommand>,
    waypoints: runtime::Subscriber<shared_types::Waypoints>,
    seen_truth: Vec<TruthSample>,
    seen_commands: Vec<CommandSample>,
    seen_waypoints: Vec<WaypointSample>,
    _bus: Bus,
}

impl Observer {
    fn open(prefix: &str) -> Result<Self, HarnessError> {
        let bus = Bus::open(&BusConfig::with_prefix(prefix), "chaos_observer")
            .map_err(|e| err("observer", e))?;
        let o = |e| err("observer", e);
        Ok(Self {
            truth: bus.subscriber(SIM_GROUND_TRUTH, 512).map_err(o)?,
            commands: bus.subscriber(VELOCITY_COMMAND, 512).map_err(o)?,
            waypoints: bus.subscriber(WAYPOINTS, 512).map_err(o)?,
            seen_truth: Vec::new(),
            seen_commands: Vec::new(),
            seen_waypoints: Vec::new(),
            _bus: bus,
        })
    }

    fn drain(&mut self) {
        let _ = self.truth.drain(|t| {
            if t.hovering <= 1 && t.header.stamp_ns > 0 {
                self.seen_truth.push(TruthSample {
                    stamp_ns: t.header.stamp_ns,
                    step: t.header.step,
                    hovering: t.hovering == 1,
                    sticks: t.command,
                    payload_px: [t.payload_u_px, t.payload_v_px],
                });
            }
        });
        let _ = self.commands.drain(|c| {
            self.seen_commands.push(CommandSample {
                stamp_ns: c.header.stamp_ns,
                step: c.header.step,
                deadline_ns: c.deadline_ns,
                planned: c.source() == Some(CommandSource::Planner),
                v: [c.vx, c.vy, c.vz].map(|v| v.clamp(-1.0, 1.0)),
            });
        });
        let _ = self.waypoints.drain(|w| {
            self.seen_waypoints.push(WaypointSample {
                stamp_ns: w.header.stamp_ns,
                target_px: (w.started == 1 && w.count > 0).then_some([w.u_px[0], w.v_px[0]]),
            });
        });
    }
}

/// A fault in progress or done.
struct Slot {
    planned: Planned,
    start_ns: Option<u64>,
    end_ns: Option<u64>,
}

fn fly_sortie(
    index: usize,
    seed: u64,
    seconds: f64,
    base: &Path,
    dir: &Path,
    bin: &Path,
) -> Result<Sortie, HarnessError> {
    let domain = DomainGuard::new(&format!("chaos{index}"));
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).map_err(|e| err(&dir.display().to_string(), e))?;
    let plan = schedule(seed, seconds, &launch_processes(base)?);
    let (mission, processes) =
        write_rig_mission(base, &world_patch(&plan, seconds), domain.prefix(), dir)?;
    let flush_period_s = flush_period(&mission)?;
    let mut observer = Observer::open(domain.prefix())?;
    let mut run = ProcessSet::new(&mission, domain.prefix(), dir, bin, &[]);
    for p in &processes {
        run.spawn(p).map_err(|e| err(p, e))?;
        if p == "logger" {
            std::thread::sleep(Duration::from_millis(300));
        }
    }
    let mut slots: Vec<Slot> = plan
        .iter()
        .map(|&planned| Slot {
            planned,
            start_ns: None,
            end_ns: None,
        })
        .collect();
    let mut exits = Vec::new();
    let started = Instant::now();
    let mut origin_ns = None;
    loop {
        let _ = observer.truth.wait_wakeup(Duration::from_millis(5));
        observer.drain();
        let now = runtime::monotonic_ns();
        supervise(&mut run, &slots, now, &mut exits)?;
        let Some(origin) = origin_ns.or(observer.seen_truth.first().map(|t| t.stamp_ns)) else {
            if started.elapsed() > Duration::from_secs(30) {
                return Err(HarnessError(
                    "the drone never took off (no ground truth in 30 s)".into(),
                ));
            }
            continue;
        };
        origin_ns = Some(origin);
        for slot in &mut slots {
            step_fault(&mut run, slot, origin, now)?;
        }
        let sim_gone = run.live("sim_world").is_none();
        if now >= origin + (seconds * 1e9) as u64 || sim_gone {
            break;
        }
    }
    let stop_ns = runtime::monotonic_ns();
    let order: Vec<&str> = processes.iter().rev().map(String::as_str).collect();
    let clean_stop = run.stop(&order);
    std::thread::sleep(Duration::from_millis(100));
    observer.drain();
    let takeoffs = run
        .lines_where(|l| l.process == "sim_world" && l.text.contains("take-offs"))
        .last()
        .and_then(|l| l.rsplit(", ").next()?.split(' ').next()?.parse().ok());
    let seen_truth = std::mem::take(&mut observer.seen_truth);
    let seen_commands = std::mem::take(&mut observer.seen_commands);
    let seen_waypoints = std::mem::take(&mut observer.seen_waypoints);
    // The observer's node must be gone before the domain can close.
    drop(observer);
    let leftovers = match runtime::close_domain(&BusConfig::with_prefix(domain.prefix())) {
        Ok(runtime::DomainClose::Closed { .. }) => {
            crate::wait_for_no_leftovers(domain.prefix(), Duration::from_secs(2))
        }
        other => vec![PathBuf::from(format!("domain not closed: {other:?}"))],
    };
    let faults = slots
        .iter()
        .filter_map(|s| {
            Some(Applied {
                planned: s.planned,
                start_ns: s.start_ns?,
                end_ns: s.end_ns.unwrap_or(stop_ns),
            })
        })
        .collect();
    let logs = run.logs.clone();
    drop(run);
    write_observed(dir, &seen_truth, &seen_commands, &seen_waypoints)?;
    Ok(Sortie {
        index,
        seed,
        seconds,
        faults,
        origin_ns: origin_ns.unwrap_or(stop_ns),
        stop_ns,
        truth: seen_truth,
        commands: seen_commands,
        waypoints: seen_waypoints,
        logs,
        flush_period_s,
        takeoffs,
        exits,
        clean_stop,
        leftovers,
    })
}

/// What the observer saw, one JSON object a line (`observed.jsonl` in the sortie's
/// directory), for a look at a violation.
fn write_observed(
    dir: &Path,
    truth: &[TruthSample],
    commands: &[CommandSample],
    waypoints: &[WaypointSample],
) -> Result<(), HarnessError> {
    use std::io::Write as _;
    let path = dir.join("observed.jsonl");
    let fail = |e: &dyn std::fmt::Display| err(&path.display().to_string(), e);
    let file = std::fs::File::create(&path).map_err(|e| fail(&e))?;
    let mut out = std::io::BufWriter::new(file);
    let lines = truth
        .iter()
        .map(|t| serde_json::json!({ "truth": t }))
        .chain(commands.iter().map(|c| serde_json::json!({ "command": c })))
        .chain(
            waypoints
                .iter()
                .map(|w| serde_json::json!({ "waypoint": w })),
        );
    for l in lines {
        writeln!(out, "{l}").map_err(|e| fail(&e))?;
    }
    out.flush().map_err(|e| fail(&e))
}

/// The mission's `[launch] processes`, each one of the real-drone path's.
fn launch_processes(mission: &Path) -> Result<Vec<&'static str>, HarnessError> {
    let text = std::fs::read_to_string(mission).map_err(|e| err("mission", e))?;
    let table: toml::Table = text.parse().map_err(|e| err("mission", e))?;
    let list = table
        .get("launch")
        .and_then(|l| l.get("processes"))
        .and_then(toml::Value::as_array)
        .ok_or_else(|| HarnessError("mission: no [launch] processes".into()))?;
    list.iter()
        .map(|p| {
            let name = p.as_str().unwrap_or_default();
            PROCESSES
                .iter()
                .copied()
                .find(|q| *q == name)
                .ok_or_else(|| {
                    HarnessError(format!(
                        "[launch] processes: {name:?} is no process of the real-drone path"
                    ))
                })
        })
        .collect()
}

/// The mission's `[logger] flush_period_s`.
fn flush_period(mission: &Path) -> Result<f64, HarnessError> {
    let text = std::fs::read_to_string(mission).map_err(|e| err("mission", e))?;
    let table: toml::Table = text.parse().map_err(|e| err("mission", e))?;
    table
        .get("logger")
        .and_then(|l| l.get("flush_period_s"))
        .and_then(toml::Value::as_float)
        .ok_or_else(|| HarnessError("mission: no [logger] flush_period_s".into()))
}

/// Starts or ends `slot`'s fault when it is due (world faults run themselves: only their
/// times are noted).
fn step_fault(
    run: &mut ProcessSet,
    slot: &mut Slot,
    origin: u64,
    now: u64,
) -> Result<(), HarnessError> {
    let at = origin + (slot.planned.at_s * 1e9) as u64;
    let until = at + (slot.planned.for_s * 1e9) as u64;
    if slot.start_ns.is_none() && now >= at {
        slot.start_ns = Some(now);
        match slot.planned.fault {
            ChaosFault::Kill(p) => {
                if let Some(proc_) = run.live(p) {
                    proc_.guard.kill();
                    proc_.exited = Some((now, "killed (-9) by the chaos run".into()));
                }
            }
            ChaosFault::Stop(p) => {
                if let Some(proc_) = run.live(p) {
                    proc_.guard.signal(libc::SIGSTOP);
                }
            }
            ChaosFault::World(_) => slot.start_ns = Some(at),
        }
    }
    if slot.start_ns.is_some() && slot.end_ns.is_none() && now >= until {
        slot.end_ns = Some(now);
        match slot.planned.fault {
            ChaosFault::Kill(p) => respawn(run, p)?,
            ChaosFault::Stop(p) => {
                if let Some(proc_) = run.live(p) {
                    proc_.guard.signal(libc::SIGCONT);
                }
            }
            ChaosFault::World(_) => slot.end_ns = Some(until),
        }
    }
    Ok(())
}

/// Restarts `process` as the launcher would with every process given a restart policy: the
/// link takes the airborne drone over, the planner rejoins the path where the payload is
/// (not back at its start), the rest start afresh.
fn respawn(run: &mut ProcessSet, process: &str) -> Result<(), HarnessError> {
    let how = match process {
        "tello_link" => Restart::TakeOver,
        "mpc_planner" => Restart::Rejoin,
        _ => Restart::Fresh,
    };
    run.restart(process, how).map_err(|e| err(process, e))
}

/// Notes every process that exited on its own and restarts it. A link that dies while the
/// run has it stopped was killed by the watchdog, as it should be; any other exit is not
/// expected (sim_world's is the end of the sortie).
fn supervise(
    run: &mut ProcessSet,
    slots: &[Slot],
    now: u64,
    exits: &mut Vec<(String, u64, String, bool)>,
) -> Result<(), HarnessError> {
    let before: Vec<bool> = run.procs.iter().map(|p| p.exited.is_some()).collect();
    run.reap();
    let mut dead = Vec::new();
    for (p, was) in run.procs.iter().zip(before) {
        if let (false, Some((at, how))) = (was, &p.exited) {
            dead.push((p.name.clone(), *at, how.clone()));
        }
    }
    for (name, at, how) in dead {
        let stopped_by_us = slots.iter().any(|s| {
            s.planned.fault == ChaosFault::Stop("tello_link")
                && s.start_ns.is_some_and(|t| t <= at)
                && s.end_ns.is_none_or(|t| t + 200_000_000 >= now)
        });
        let expected = name == "tello_link" && stopped_by_us;
        let how = match run.printed("sim_world", "the drone landed") {
            Some(_) if name == "sim_world" => format!("the drone landed; {how}"),
            _ => how,
        };
        exits.push((name.clone(), at, how, expected));
        if name != "sim_world" {
            respawn(run, &name)?;
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const ALL: [&str; 7] = PROCESSES;

    #[test]
    fn a_seed_gives_one_schedule_of_faults_in_sequence_inside_the_sortie() {
        let a = schedule(3, 120.0, &ALL);
        assert_eq!(a, schedule(3, 120.0, &ALL));
        assert_ne!(a, schedule(4, 120.0, &ALL));
        assert!(a.len() >= 15, "{a:?}");
        assert!(a[0].at_s == WARMUP_S);
        for w in a.windows(2) {
            assert!(
                w[1].at_s >= w[0].at_s + w[0].for_s + GAP_S.0 - 1e-9,
                "{w:?}"
            );
        }
        let last = a.last().unwrap();
        assert!(last.at_s + last.for_s <= 120.0 - QUIET_END_S);
        assert!(a.iter().all(|p| !matches!(
            p.fault,
            ChaosFault::Kill("sim_world") | ChaosFault::Stop("sim_world")
        )));
        assert!(a
            .iter()
            .filter(|p| p.fault == ChaosFault::Kill("tello_link"))
            .all(|p| p.for_s == 0.0));
        // Only the mission's processes are hit.
        let few = schedule(3, 120.0, &["logger", "sim_world", "watchdog"]);
        assert!(few.iter().all(|p| match p.fault {
            ChaosFault::Kill(q) | ChaosFault::Stop(q) => ["logger", "watchdog"].contains(&q),
            ChaosFault::World(_) => true,
        }));
    }

    #[test]
    fn the_world_faults_of_a_schedule_go_where_the_mission_configures_them() {
        let plan: Vec<Planned> = WORLD_FAULTS
            .iter()
            .enumerate()
            .map(|(i, &w)| Planned {
                at_s: 10.0 + 5.0 * i as f64,
                for_s: 2.0,
                fault: ChaosFault::World(w),
            })
            .collect();
        let dir = crate::TempDir::new("chaos_patch").unwrap();
        let (mission, _) = write_rig_mission(
            &crate::workspace_root().join("config/sim_rig.toml"),
            &world_patch(&plan, 60.0),
            "chaos_patch_",
            dir.path(),
        )
        .unwrap();
        let text = std::fs::read_to_string(&mission).unwrap();
        let table: toml::Table = text.parse().unwrap();
        let sim = &table["sim_world"];
        assert_eq!(sim["link"]["faults"].as_array().unwrap().len(), 5);
        assert_eq!(sim["world"]["occlusions"].as_array().unwrap().len(), 1);
        assert_eq!(sim["world"]["camera_knocks"].as_array().unwrap().len(), 1);
        assert_eq!(sim["frozen_frames"].as_array().unwrap().len(), 1);
    }
}
