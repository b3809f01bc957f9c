//! Flying by hand with a planner running: `config/teleop_sim.toml` under launch.sh with the
//! PID planner added, keys scripted on launch.sh's stdin (teleop reads them). The link flies
//! the teleop's commands alone (`pilot = "manual"`): the planner's are refused, never flown;
//! `q` ends the run in order.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use harness::faults::write_rig_mission;
use harness::{bin_dir, workspace_root, ChildGuard, TempDir};
use shared_types::{CommandSource, SimGroundTruth, VelocityCommand, WireMessage};

const WITH_PLANNER: &str = r#"
[launch]
processes = ["logger", "watchdog", "sim_world", "camera_tracker", "mpc_planner", "teleop", "tello_link"]
duration_s = 60.0

[mpc_planner]
controller = "pid"
path = "circle"
"#;

#[test]
fn the_link_flies_the_teleop_alone_while_a_planner_commands_and_q_ends_the_run() {
    let tmp = TempDir::new("teleop_rig").unwrap();
    let domain = harness::DomainGuard::new("teleop_rig");
    let (mission, _) = write_rig_mission(
        &workspace_root().join("config/teleop_sim.toml"),
        WITH_PLANNER,
        domain.prefix(),
        tmp.path(),
    )
    .unwrap();
    let mut launch = ChildGuard::spawn_group(
        "launch.sh",
        Command::new(workspace_root().join("scripts/launch.sh"))
            .arg("--config")
            .arg(&mission)
            .arg("--no-build")
            .env("LF_BIN_DIR", bin_dir())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(tmp.path().join("launch.err")).unwrap()),
    )
    .unwrap();
    let mut keys = launch.stdin().unwrap();
    let lines = launch.stdout_lines().unwrap();
    // Read stdout on a thread, so the launcher never blocks on it.
    let (tx, rx) = crossbeam_channel::unbounded::<String>();
    std::thread::spawn(move || {
        for l in lines.map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let mut out = Vec::new();
    let wait_for = |what: &str, out: &mut Vec<String>, timeout: Duration| {
        let start = Instant::now();
        while !out.iter().any(|l: &String| l.contains(what)) {
            assert!(
                start.elapsed() < timeout,
                "no `{what}`:\n{}",
                out.join("\n")
            );
            if let Ok(l) = rx.recv_timeout(Duration::from_millis(50)) {
                out.push(l);
            }
        }
    };
    // Airborne: the link has taken off (it hovers: no key yet).
    wait_for(
        "tello emulator listening",
        &mut out,
        Duration::from_secs(30),
    );
    std::thread::sleep(Duration::from_secs(4));
    // `d` held for 4 s: right, nothing else.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(4) {
        keys.write_all(b"d").unwrap();
        keys.flush().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(1));
    keys.write_all(b"q").unwrap();
    keys.flush().unwrap();
    let status = launch
        .wait_timeout(Duration::from_secs(20))
        .expect("q did not end the run");
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
        out.push(l);
    }
    let text = out.join("\n");
    assert!(status.success(), "{status}\n{text}");
    let refused = out
        .iter()
        .find_map(|l| {
            l.strip_prefix("tello_link: ")?
                .split_once(" commands not flown: their source is not the pilot")
                .map(|(n, _)| n.parse::<u64>().unwrap())
        })
        .unwrap_or_else(|| panic!("the link refused nothing:\n{text}"));
    assert!(refused > 20, "{refused} refused\n{text}");

    // From the log: the planner asked for other axes; the drone flew right alone.
    let log = out
        .iter()
        .find_map(|l| l.strip_prefix("log: "))
        .unwrap_or_else(|| panic!("no log: line\n{text}"))
        .to_owned();
    let (planner_other_axes, flown_right, flown_other) = axes(Path::new(&log));
    assert!(planner_other_axes > 0, "the planner commanded only vx");
    assert!(flown_right > 5, "{flown_right} ticks flown right");
    assert_eq!(flown_other, 0, "an axis the teleop never pressed was flown");
    assert!(harness::wait_for_no_leftovers(domain.prefix(), Duration::from_secs(3)).is_empty());
}

/// From the log: the planner's commands on vy or vz, and the ticks the drone flew right
/// (vx > 0.3) and flew any other axis.
fn axes(log: &Path) -> (u64, u64, u64) {
    let (mut planner_other_axes, mut flown_right, mut flown_other) = (0, 0, 0);
    flight_log::read_log(log, |m| match m.topic {
        "latent_flight/velocity_command" => {
            let c = VelocityCommand::from_json(m.data).unwrap();
            if c.source() == Some(CommandSource::Planner) && (c.vy != 0.0 || c.vz != 0.0) {
                planner_other_axes += 1;
            }
        }
        "latent_flight/sim_ground_truth" => {
            let g = SimGroundTruth::from_json(m.data).unwrap();
            if g.command[0] > 0.3 {
                flown_right += 1;
            }
            if g.command[1] != 0.0 || g.command[2] != 0.0 {
                flown_other += 1;
            }
        }
        _ => {}
    })
    .unwrap();
    (planner_other_axes, flown_right, flown_other)
}
