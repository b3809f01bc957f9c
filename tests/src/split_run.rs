//! A run split across two hosts ([`crate::two_hosts`]): config/drone_side.toml and
//! config/base_station.toml, each under its own launcher in its own namespace, with the
//! network cut or slowed on a schedule; and what the two logs say about it.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use shared_types::{
    ClockOffset, Health, PayloadObservation, SimGroundTruth, VelocityCommand, WireMessage,
};

use crate::faults::write_rig_mission;
use crate::mission_patch::{toml_path, write_patched};
use crate::two_hosts::{TwoHosts, DRONE_ADDR, RELAY_PORT, TUNNEL_PORT};
use crate::{workspace_root, HarnessError};

/// What happens to the network, `at_s` after the drone side started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NetEvent {
    /// The veth goes down (`true`) or up.
    Cut(bool),
    /// Each direction's bytes held this long from now on.
    Delay(Duration),
}

/// A split run to fly.
#[derive(Debug, Clone)]
pub struct SplitPlan {
    /// The binaries.
    pub bin_dir: PathBuf,
    /// Where the missions, logs and outputs go.
    pub dir: PathBuf,
    /// The drone side's run, s (the base station's is longer: it stops after).
    pub duration_s: f64,
    /// How far the base station's CLOCK_MONOTONIC runs ahead of the drone side's.
    pub clock_offset_s: u32,
    /// TOML merged into the drone side's mission.
    pub drone_patch: String,
    /// TOML merged into the base station's (the planner, say).
    pub base_patch: String,
    /// The network's schedule.
    pub events: Vec<(f64, NetEvent)>,
    /// The base station's clock probes' period, s (`[tunnel] probe_period_s`; the default
    /// when `None`): each is a round trip through both tunnels.
    pub probe_period_s: Option<f64>,
    /// iceoryx2 prefixes of the two sides (each launcher appends its run's id).
    pub prefixes: (String, String),
}

impl SplitPlan {
    /// Whether the network is slowed at some point: then the base station meets the drone
    /// side through the delaying relay from the start, else straight over the veth.
    pub fn delays(&self) -> bool {
        self.events
            .iter()
            .any(|(_, e)| matches!(e, NetEvent::Delay(_)))
    }
}

/// What a split run left.
#[derive(Debug, Clone)]
pub struct SplitRun {
    /// The drone side's log.
    pub drone_log: PathBuf,
    /// The base station's.
    pub base_log: PathBuf,
    /// When each event happened: CLOCK_MONOTONIC (the drone side's) and CLOCK_REALTIME.
    pub events: Vec<(u64, u64, NetEvent)>,
}

fn launch(
    mut cmd: std::process::Command,
    plan: &SplitPlan,
    side: &str,
    mission: &Path,
    secs: f64,
) -> Result<Child, HarnessError> {
    let out = std::fs::File::create(plan.dir.join(format!("{side}.out")))
        .and_then(|o| Ok((o.try_clone()?, o)))
        .map_err(|e| HarnessError(format!("{side}.out: {e}")))?;
    let err = std::fs::File::create(plan.dir.join(format!("{side}.err")))
        .map_err(|e| HarnessError(format!("{side}.err: {e}")))?;
    cmd.arg("--bin-dir")
        .arg(&plan.bin_dir)
        .arg("--config")
        .arg(mission)
        .args(["--duration", &secs.to_string()])
        .stdin(Stdio::null())
        .stdout(out.1)
        .stderr(err);
    drop(out.0);
    cmd.spawn()
        .map_err(|e| HarnessError(format!("starting the {side}'s launcher: {e}")))
}

/// The two missions, in `plan.dir`.
fn missions(plan: &SplitPlan) -> Result<(PathBuf, PathBuf), HarnessError> {
    let config = workspace_root().join("config");
    let drone_dir = plan.dir.join("drone");
    let base_dir = plan.dir.join("base");
    for d in [&drone_dir, &base_dir] {
        std::fs::create_dir_all(d).map_err(|e| HarnessError(format!("{}: {e}", d.display())))?;
    }
    let drone_patch = format!(
        "{}\n[tunnel]\nlisten = [\"tcp/{DRONE_ADDR}:{TUNNEL_PORT}\"]\n",
        plan.drone_patch
    );
    let (drone, _) = write_rig_mission(
        &config.join("drone_side.toml"),
        &drone_patch,
        &plan.prefixes.0,
        &drone_dir,
    )?;
    let port = if plan.delays() {
        RELAY_PORT
    } else {
        TUNNEL_PORT
    };
    let probes = plan
        .probe_period_s
        .map_or(String::new(), |p| format!("probe_period_s = {p}\n"));
    let base_patch = format!(
        "{}\n[bus]\nprefix = \"{}\"\n\n[logger]\ndir = {}\n\n[tunnel]\nconnect = [\"tcp/{DRONE_ADDR}:{port}\"]\n{probes}",
        plan.base_patch,
        plan.prefixes.1,
        toml_path(&base_dir)
    );
    let base = base_dir.join("mission.toml");
    write_patched(&config.join("base_station.toml"), &base_patch, &base)?;
    Ok((drone, base))
}

fn log_of(dir: &Path, side: &str) -> Result<PathBuf, HarnessError> {
    let out = std::fs::read_to_string(dir.join(format!("{side}.out"))).unwrap_or_default();
    out.lines()
        .find_map(|l| l.strip_prefix("log: "))
        .map(PathBuf::from)
        .ok_or_else(|| {
            HarnessError(format!(
                "the {side}'s launcher printed no log (see {}/{side}.err)",
                dir.display()
            ))
        })
}

fn wait(child: &mut Child, side: &str, timeout: Duration) -> Result<(), HarnessError> {
    let t = Instant::now();
    while t.elapsed() < timeout {
        if let Ok(Some(status)) = child.try_wait() {
            return if status.success() {
                Ok(())
            } else {
                Err(HarnessError(format!("the {side}'s run failed ({status})")))
            };
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = child.kill();
    let _ = child.wait();
    Err(HarnessError(format!(
        "the {side}'s run did not end in {timeout:?}"
    )))
}

/// Flies `plan`: both sides, the network's events on schedule.
pub fn fly(plan: &SplitPlan) -> Result<SplitRun, HarnessError> {
    let (drone_mission, base_mission) = missions(plan)?;
    let hosts = TwoHosts::create()?;
    if plan.delays() {
        hosts.start_relay()?;
    }
    let launcher = plan.bin_dir.join("launch");
    let started = Instant::now();
    let mut drone = launch(
        hosts.drone(&launcher),
        plan,
        "drone",
        &drone_mission,
        plan.duration_s,
    )?;
    // The base station comes up a second later (either order works) and stops after.
    std::thread::sleep(Duration::from_secs(1));
    let base_cmd = hosts.base(&launcher, plan.clock_offset_s);
    let mut base = launch(base_cmd, plan, "base", &base_mission, plan.duration_s + 4.0)?;
    let mut events = Vec::new();
    for &(at_s, event) in &plan.events {
        std::thread::sleep(Duration::from_secs_f64(at_s).saturating_sub(started.elapsed()));
        match event {
            NetEvent::Cut(down) => hosts.cut(down)?,
            NetEvent::Delay(d) => hosts.delay(d),
        }
        events.push((runtime::host_monotonic_ns(), runtime::realtime_ns(), event));
    }
    let limit = Duration::from_secs_f64(plan.duration_s + 60.0);
    let drone_done = wait(&mut drone, "drone side", limit);
    let base_done = wait(&mut base, "base station", limit);
    drone_done?;
    base_done?;
    Ok(SplitRun {
        drone_log: log_of(&plan.dir, "drone")?,
        base_log: log_of(&plan.dir, "base")?,
        events,
    })
}

/// A message of a log, with the logger's receive time (its host's wall clock; the base
/// station's follows the drone side's).
#[derive(Debug, Clone, Copy)]
pub struct Logged<T> {
    /// CLOCK_REALTIME ns at the logger.
    pub log_time_ns: u64,
    /// The message.
    pub msg: T,
}

/// What one log holds that the measurements use.
#[derive(Debug, Default)]
pub struct SideLog {
    /// Observations.
    pub observations: Vec<Logged<PayloadObservation>>,
    /// Commands.
    pub commands: Vec<Logged<VelocityCommand>>,
    /// Ground truth (the drone side's).
    pub truth: Vec<SimGroundTruth>,
    /// The link's Health.
    pub link_health: Vec<Health>,
    /// The clock offsets the base station's tunnel measured.
    pub offsets: Vec<ClockOffset>,
}

/// Reads `log`.
pub fn read(log: &Path) -> Result<SideLog, HarnessError> {
    let mut s = SideLog::default();
    let mut bad = None;
    flight_log::read_log(log, |m| {
        let t = m.log_time_ns;
        let parsed = match m.topic {
            "latent_flight/payload_observation" => {
                PayloadObservation::from_json(m.data).map(|msg| {
                    s.observations.push(Logged {
                        log_time_ns: t,
                        msg,
                    })
                })
            }
            "latent_flight/velocity_command" => VelocityCommand::from_json(m.data).map(|msg| {
                s.commands.push(Logged {
                    log_time_ns: t,
                    msg,
                })
            }),
            "latent_flight/sim_ground_truth" => {
                SimGroundTruth::from_json(m.data).map(|msg| s.truth.push(msg))
            }
            "latent_flight/clock_offset" => {
                ClockOffset::from_json(m.data).map(|o| s.offsets.push(o))
            }
            "latent_flight/health" => Health::from_json(m.data).map(|h| {
                if h.process.as_str() == "tello_link" {
                    s.link_health.push(h);
                }
            }),
            _ => Ok(()),
        };
        if let Err(e) = parsed {
            bad.get_or_insert(format!("{}: {e}", m.topic));
        }
    })
    .map_err(|e| HarnessError(format!("{}: {e}", log.display())))?;
    match bad {
        Some(e) => Err(HarnessError(format!("{}: {e}", log.display()))),
        None => Ok(s),
    }
}

/// Latencies of one tick's command, ms.
#[derive(Debug, Clone, Copy)]
pub struct TickLatency {
    /// When the command reached the drone side (its wall clock, ns).
    pub arrived_ns: u64,
    /// From the observation it was planned from to its arrival on the drone side.
    pub total_ms: f64,
    /// The observation's way out (drone side's logger to the base station's).
    pub out_ms: f64,
    /// The command's way back (base station's logger to the drone side's).
    pub back_ms: f64,
}

impl TickLatency {
    /// What the network added: the observation's way out plus the command's way back.
    pub fn hop_ms(&self) -> f64 {
        self.out_ms + self.back_ms
    }
}

/// Each planned command's latencies, from the observation it names (both logs).
pub fn latencies(drone: &SideLog, base: &SideLog) -> Vec<TickLatency> {
    use std::collections::HashMap;
    let key = |o: &PayloadObservation| (o.header.step, o.frame_seq);
    let obs_drone: HashMap<_, u64> = drone
        .observations
        .iter()
        .map(|o| (key(&o.msg), o.log_time_ns))
        .collect();
    let obs_base: HashMap<_, u64> = base
        .observations
        .iter()
        .map(|o| (key(&o.msg), o.log_time_ns))
        .collect();
    let cmd_base: HashMap<_, u64> = base
        .commands
        .iter()
        .map(|c| (c.msg.header.step, c.log_time_ns))
        .collect();
    drone
        .commands
        .iter()
        .filter_map(|c| {
            let k = (c.msg.obs_step, c.msg.obs_frame_seq);
            let (seen, out) = (obs_drone.get(&k)?, obs_base.get(&k)?);
            let sent = cmd_base.get(&c.msg.header.step)?;
            let ms = |a: u64, b: u64| (a as f64 - b as f64) * 1e-6;
            let (out_ms, back_ms) = (ms(*out, *seen), ms(c.log_time_ns, *sent));
            Some(TickLatency {
                arrived_ns: c.log_time_ns,
                total_ms: ms(c.log_time_ns, *seen),
                out_ms,
                back_ms,
            })
        })
        .collect()
}

/// The `q` quantile of `xs` (nearest rank); NaN for none.
pub fn quantile(xs: &[f64], q: f64) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n => v[((q * n as f64).ceil() as usize).clamp(1, n) - 1],
    }
}

/// The link's missed command deadlines (hovers), as its Health last said before `until_ns`
/// (its stamps: CLOCK_MONOTONIC of the drone side).
pub fn missed_by(drone: &SideLog, until_ns: u64) -> u64 {
    drone
        .link_health
        .iter()
        .filter(|h| h.header.stamp_ns <= until_ns)
        .map(|h| h.missed_deadlines)
        .max()
        .unwrap_or(0)
}
