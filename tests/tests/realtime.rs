//! The real-time failsafes, through the real binaries on their own prefix: the planner
//! killed (-9) and restarted mid-flight, the logger killed, and the Tello link path under
//! packet loss and duplicates with the camera as rendered frames through the real tracker,
//! ended by SIGINT to launch.sh.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines)]

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use harness::{bin, bin_dir, workspace_root, write_mission, ChildGuard, DomainGuard, TempDir};
use runtime::{Bus, BusConfig};
use shared_types::topics::SIM_GROUND_TRUTH;
use shared_types::SimGroundTruth;

fn spawn(name: &str, config: &Path, prefix: &str, extra: &[&str]) -> ChildGuard {
    ChildGuard::spawn(
        name,
        Command::new(bin(name))
            .arg("--config")
            .arg(config)
            .arg("--prefix")
            .arg(prefix)
            .args(extra),
    )
    .unwrap()
}

/// Reads ground truth until `pred` holds for one (returned) or `timeout` passes.
fn truth_until(
    truth: &runtime::Subscriber<SimGroundTruth>,
    timeout: Duration,
    mut pred: impl FnMut(&SimGroundTruth) -> bool,
) -> Option<SimGroundTruth> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        truth.wait_wakeup(Duration::from_millis(10)).unwrap();
        let mut found = None;
        truth
            .drain(|t| {
                if found.is_none() && pred(&t) {
                    found = Some(t);
                }
            })
            .unwrap();
        if found.is_some() {
            return found;
        }
    }
    None
}

#[test]
fn killing_the_planner_hovers_the_drone_a_restart_resumes_and_a_killed_logger_leaves_a_readable_log(
) {
    let tmp = TempDir::new("rt_kill").unwrap();
    let domain = DomainGuard::new("rt_kill");
    let prefix = domain.prefix().to_owned();
    let config = write_mission(
        tmp.path(),
        &prefix,
        r#"[clock]
mode = "realtime"

[logger]
dir = "logs"
flush_period_s = 0.5

[sim_world]
duration_s = 14.0

[sim_world.world]
start_pos_m = [0.45, 0.0, 1.35]

[mpc_planner]
controller = "pid"
path = "circle"
budget_ms = 100
"#,
    )
    .unwrap();
    let log = tmp.path().join("run.mcap");
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_observer").unwrap();
    let truth = bus.subscriber(SIM_GROUND_TRUTH, 256).unwrap();
    let mut logger = spawn(
        "logger",
        &config,
        &prefix,
        &["--output", log.to_str().unwrap()],
    );
    let mut planner = spawn("mpc_planner", &config, &prefix, &[]);
    let mut sim = spawn("sim_world", &config, &prefix, &[]);

    // Flying on the planner's commands.
    let flying = truth_until(&truth, Duration::from_secs(15), |t| t.hovering == 0);
    assert!(
        flying.is_some(),
        "the planner's commands never reached the drone"
    );
    std::thread::sleep(Duration::from_secs(2));

    // kill -9 the planner: the drone side hovers within 0.5 s.
    truth.drain(|_| {}).unwrap();
    let killed_ns = runtime::monotonic_ns();
    planner.kill();
    let hover = truth_until(&truth, Duration::from_secs(3), |t| {
        t.hovering == 1 && t.header.stamp_ns >= killed_ns
    })
    .expect("no hover after the planner died");
    let to_hover_s = hover.header.stamp_ns.saturating_sub(killed_ns) as f64 * 1e-9;
    assert!(to_hover_s <= 0.5, "hover {to_hover_s:.3} s after kill -9");
    assert_eq!(hover.command, [0.0; 3], "hovering means a zero command");

    // Restart it: commands resume within 2 s.
    std::thread::sleep(Duration::from_secs(1));
    let restarted_ns = runtime::monotonic_ns();
    let mut planner = spawn("mpc_planner", &config, &prefix, &[]);
    let resumed = truth_until(&truth, Duration::from_secs(5), |t| {
        t.hovering == 0 && t.header.stamp_ns >= restarted_ns
    })
    .expect("commands never resumed after the restart");
    let to_resume_s = resumed.header.stamp_ns.saturating_sub(restarted_ns) as f64 * 1e-9;
    assert!(
        to_resume_s <= 2.0,
        "commands resumed {to_resume_s:.3} s after the restart"
    );

    // kill -9 the logger: what it flushed is readable.
    std::thread::sleep(Duration::from_secs(1));
    logger.kill();
    let mut truths = 0u64;
    let summary = flight_log::read_log(&log, |m| {
        if m.topic == SIM_GROUND_TRUTH.info.name {
            truths += 1;
        }
    })
    .unwrap();
    assert!(
        !summary.complete,
        "a killed logger cannot have finished the file"
    );
    // What the schedule above guarantees at 4 Hz: 2 s of commands before the planner's
    // kill, and the 1 s after they resumed less the flush period (0.5 s) the kill may cut:
    // 8 + 2. (12 had been a guess; CI once logged 11.)
    assert!(
        summary.count("latent_flight/velocity_command") >= 10,
        "{summary}"
    );
    assert!(truths >= 12, "{truths} ground-truth messages recorded");

    // The rest of the run is unaffected: sim_world finishes its flight.
    let status = sim
        .wait_timeout(Duration::from_secs(20))
        .expect("sim_world ended");
    assert!(status.success());
    planner.signal(libc::SIGINT);
    assert!(planner
        .wait_timeout(Duration::from_secs(5))
        .unwrap()
        .success());
    drop((truth, bus));
}

#[test]
fn the_real_drone_path_keeps_flying_through_loss_and_duplicates_and_a_terminals_ctrl_c_lands_and_finishes_the_log(
) {
    let tmp = TempDir::new("rt_link").unwrap();
    let domain = DomainGuard::new("rt_link");
    let prefix = domain.prefix().to_owned();
    let (drone, state) = (
        harness::free_udp_port().unwrap(),
        harness::free_udp_port().unwrap(),
    );
    let iox = workspace_root().join("config/iceoryx2.toml");
    let config = tmp.path().join("link.toml");
    std::fs::write(
        &config,
        format!(
            r#"[launch]
processes = ["logger", "sim_world", "camera_tracker", "mpc_planner", "tello_link"]
seed = 3

[bus]
prefix = "{prefix}"
iceoryx2_config = "{iox}"

[clock]
mode = "realtime"

[logger]
dir = "logs"
flush_period_s = 1.0

[sim_world]
duration_s = 120.0
camera = "pixels"

[camera_tracker]
source = {{ kind = "shm" }}

[sim_world.world]
start_pos_m = [0.45, 0.0, 1.35]

[sim_world.link]
listen = "127.0.0.1:{drone}"
state_to = "127.0.0.1:{state}"

[[sim_world.link.faults]]
loss_pct = 20.0
duplicate_pct = 20.0
reorder_pct = 10.0

[tello_link]
drone = "127.0.0.1:{drone}"
command_bind = "127.0.0.1:0"
state_bind = "127.0.0.1:{state}"
status_period_s = 0.5
# The emulator takes off at once.
takeoff_timeout_s = 1.0

[mpc_planner]
controller = "pid"
path = "circle"
"#,
            iox = iox.display()
        ),
    )
    .unwrap();
    // launch.sh leads a process group, as a shell's foreground job does.
    let mut launch = ChildGuard::spawn_group(
        "launch.sh",
        Command::new(workspace_root().join("scripts/launch.sh"))
            .arg("--config")
            .arg(&config)
            .arg("--no-build")
            .env("LF_BIN_DIR", bin_dir())
            .stdout(std::process::Stdio::piped()),
    )
    .unwrap();
    let mut lines = launch.stdout_lines().unwrap();
    // Fly a while after take-off, then Ctrl-C.
    let up = harness::wait_for_line(&mut lines, Duration::from_secs(30), |l| {
        l.starts_with("tello emulator listening")
    });
    assert!(up.is_some(), "the emulated drone never came up");
    std::thread::sleep(Duration::from_secs(14));
    let interrupted = Instant::now();
    // Ctrl-C at a terminal: SIGINT to the whole foreground group (launch.sh and whatever
    // it runs in the foreground at that moment, such as a `sleep`).
    launch.signal_group(libc::SIGINT);
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let status = launch.wait_timeout(Duration::from_secs(10)).unwrap();
    let took = interrupted.elapsed();
    let out = rest.join("\n");
    assert!(status.success(), "{out}");
    // launch.sh stops the processes one after another (the link first: it lands), each
    // within 2 s of its SIGINT, and every one exits 0 (the status above).
    let stops: Vec<(&str, u64)> = rest
        .iter()
        .filter_map(|l| l.strip_prefix("launch: stopped "))
        .filter_map(|l| {
            let (name, ms) = l.split_once(" in ")?;
            Some((name, ms.strip_suffix(" ms")?.parse().ok()?))
        })
        .collect();
    // sim_world may be gone already: it ends by itself once the link has landed the drone.
    let names: Vec<&str> = stops
        .iter()
        .map(|s| s.0)
        .filter(|n| *n != "sim_world")
        .collect();
    assert_eq!(
        names,
        ["tello_link", "mpc_planner", "camera_tracker", "logger"],
        "{out}"
    );
    // Every pipeline process within 2 s; the simulated drone answers `land` retries for a
    // moment after landing, so it is given 3 s.
    assert!(
        stops
            .iter()
            .all(|s| s.1 <= if s.0 == "sim_world" { 3000 } else { 2000 }),
        "{stops:?}"
    );
    assert!(took < Duration::from_secs(10), "{took:?}\n{out}");

    let field = |line: &str, name: &str| -> u64 {
        let words: Vec<&str> = line.split([',', ':']).map(str::trim).collect();
        words
            .iter()
            .find_map(|w| w.strip_suffix(name).and_then(|n| n.trim().parse().ok()))
            .unwrap_or_else(|| panic!("{name} in {line}"))
    };
    let link = rest
        .iter()
        .find(|l| l.starts_with("tello_link:"))
        .expect("tello_link summary");
    // Replies were lost and duplicated, none was taken for another command's: a wrong-kind
    // reply is counted as a misfit and dropped. One arriving past the settle time happens
    // under load (CI saw 1); more would mean the matching is off.
    assert!(field(link, "misfits") <= 2, "{link}");
    assert!(field(link, "unsolicited replies") > 0, "{link}");
    assert!(field(link, "answered") >= 2, "{link}");
    assert!(field(link, "rc sent") >= 40, "{link}");
    assert!(field(link, "state packets") >= 30, "{link}");
    assert!(link.ends_with("landed: shutdown"), "{link}");
    let emulator = rest
        .iter()
        .find(|l| l.starts_with("sim_world link:") && l.contains("datagrams"))
        .expect("emulator counters");
    assert!(field(emulator, "dropped") > 10, "{emulator}");
    assert!(field(emulator, "duplicated") > 10, "{emulator}");
    assert!(
        rest.iter().any(|l| l == "sim_world link: the drone landed"),
        "land was not sent: {out}"
    );
    // The camera path: rendered frames through shared memory into the real tracker.
    let tracker = rest
        .iter()
        .find(|l| l.starts_with("camera_tracker:"))
        .expect("camera_tracker counters");
    let (frames, stable) = (field(tracker, "frames"), field(tracker, "stable"));
    assert!(frames >= 150 && stable * 4 >= frames * 3, "{tracker}");
    let log = rest
        .iter()
        .find_map(|l| l.strip_prefix("log: "))
        .expect("log: line");
    let mut planned: Vec<(u64, [f64; 3])> = Vec::new();
    let mut flown: Vec<(u64, [f64; 3])> = Vec::new();
    let v3 = |v: &serde_json::Value| [0, 1, 2].map(|i| v[i].as_f64().unwrap());
    let summary = flight_log::read_log(Path::new(log), |m| {
        let v: serde_json::Value = serde_json::from_slice(m.data).unwrap();
        let t = v["header"]["stamp_ns"].as_u64().unwrap_or(0);
        match m.topic {
            "latent_flight/velocity_command" => {
                planned.push((
                    t,
                    [
                        v["vx"].as_f64().unwrap(),
                        v["vy"].as_f64().unwrap(),
                        v["vz"].as_f64().unwrap(),
                    ],
                ));
            }
            "latent_flight/sim_ground_truth" => flown.push((t, v3(&v["command"]))),
            _ => {}
        }
    })
    .unwrap();
    assert!(summary.complete, "{summary}");
    assert!(
        summary.count("latent_flight/drone_telemetry") >= 30,
        "{summary}"
    );
    // It kept flying: at half the ticks or more the emulated drone flies (as rc, to 0.01)
    // one of the planner's last three commands, although a fifth of the datagrams are lost
    // (on a quiet machine 80-100 %; a link that stopped delivering would score near 0).
    let moving: Vec<&(u64, [f64; 3])> = flown
        .iter()
        .filter(|(t, _)| planned.first().is_some_and(|p| *t > p.0 + 500_000_000))
        .collect();
    assert!(moving.len() >= 20, "{} ticks flown", moving.len());
    let matches = moving
        .iter()
        .filter(|(t, c)| {
            let recent: Vec<&[f64; 3]> = planned
                .iter()
                .filter(|(p, _)| p <= t)
                .rev()
                .take(3)
                .map(|(_, a)| a)
                .collect();
            recent
                .iter()
                .any(|a| (0..3).all(|i| (a[i].clamp(-1.0, 1.0) - c[i]).abs() <= 0.011))
        })
        .count();
    assert!(
        matches * 2 >= moving.len(),
        "the drone flew the planner's command at {matches} of {} ticks",
        moving.len()
    );
    // Every process ended on its own: nothing of the run is left in shared memory.
    let left = harness::wait_for_no_leftovers(&prefix, Duration::from_secs(3));
    assert!(left.is_empty(), "{left:?}");
}
