//! Collecting data through the real pipeline: `config/explore_sim.toml` under launch.sh for
//! 60 s (rendered camera, real tracker, the explorer, the real Tello link flying the
//! emulated drone over loopback UDP), labelled on launch.sh's command line. The payload
//! stays inside the image margin, every command is the explorer's and within its bound,
//! episodes are marked, the log trains as it is (`train --label` accepts it), and the model
//! trained on it loads and plans in the planner.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use harness::faults::write_rig_mission;
use harness::{bin, bin_dir, workspace_root, TempDir};
use shared_types::{
    CommandSource, PayloadObservation, TaskEvent, VelocityCommand, WireMessage, IMAGE_HEIGHT_PX,
    IMAGE_WIDTH_PX,
};

/// How close to the image's edge the payload's centre may come (px): half the explorer's
/// steering margin (`[explorer] margin_px` = 120). The swing of the string and a tick of
/// latency carry it past the steering margin: to 82–89 px from the edge in the flights of
/// `results/explore.md` (`scripts/explore.sh`; this test prints its spans).
const KEEP_IN_PX: f32 = 60.0;

/// Flies the mission for `seconds` under launch.sh, its log labelled `label`; the log.
fn fly(mission: &Path, seconds: u32, label: &str, dir: &Path) -> PathBuf {
    let out = Command::new(workspace_root().join("scripts/launch.sh"))
        .arg("--config")
        .arg(mission)
        .args([
            "--duration",
            &seconds.to_string(),
            "--label",
            label,
            "--no-build",
        ])
        .env("LF_BIN_DIR", bin_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let context = format!("{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{context}");
    std::fs::write(dir.join("launch.out"), &context).unwrap();
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("log: "))
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("no log: line\n{context}"))
}

/// What the log holds that the test checks.
#[derive(Default)]
struct Flown {
    observations: Vec<PayloadObservation>,
    commands: Vec<VelocityCommand>,
    episodes: Vec<TaskEvent>,
}

fn read(log: &Path) -> Flown {
    let mut f = Flown::default();
    flight_log::read_log(log, |m| match m.topic {
        "latent_flight/payload_observation" => {
            f.observations
                .push(PayloadObservation::from_json(m.data).unwrap());
        }
        "latent_flight/velocity_command" => {
            f.commands.push(VelocityCommand::from_json(m.data).unwrap());
        }
        "latent_flight/task_event" => f.episodes.push(TaskEvent::from_json(m.data).unwrap()),
        _ => {}
    })
    .unwrap();
    f
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    text
}

#[test]
fn the_explorer_keeps_the_payload_in_view_and_its_flight_trains_a_model_the_planner_flies() {
    let tmp = TempDir::new("explorer").unwrap();
    let domain = harness::DomainGuard::new("explorer");
    let (mission, _) = write_rig_mission(
        &workspace_root().join("config/explore_sim.toml"),
        "",
        domain.prefix(),
        tmp.path(),
    )
    .unwrap();
    // The command line's label replaces the mission's ([dataset] latent = [1.0]).
    let log = fly(&mission, 60, "0.5", tmp.path());
    let f = read(&log);

    // In view: every tracked observation inside the margin, none lost once flying.
    let first = f.commands.first().expect("no command").header.stamp_ns;
    let flying: Vec<&PayloadObservation> = f
        .observations
        .iter()
        .filter(|o| o.header.stamp_ns >= first)
        .collect();
    assert!(flying.len() > 1000, "{} observations", flying.len());
    let (w, h) = (IMAGE_WIDTH_PX as f32, IMAGE_HEIGHT_PX as f32);
    let outside: Vec<(f32, f32)> = flying
        .iter()
        .filter(|o| {
            !o.is_tracked()
                || o.u_px < KEEP_IN_PX
                || o.u_px > w - KEEP_IN_PX
                || o.v_px < KEEP_IN_PX
                || o.v_px > h - KEEP_IN_PX
        })
        .map(|o| (o.u_px, o.v_px))
        .collect();
    let span = |f: fn(&PayloadObservation) -> f32| {
        let v: Vec<f32> = flying.iter().map(|o| f(o)).collect();
        (
            v.iter().copied().fold(f32::MAX, f32::min),
            v.iter().copied().fold(f32::MIN, f32::max),
        )
    };
    println!(
        "u within {:?}, v within {:?} px",
        span(|o| o.u_px),
        span(|o| o.v_px)
    );
    assert!(outside.is_empty(), "out of the margin or lost: {outside:?}");

    // The explorer's commands alone, within its bound, moving; an episode every 30 s.
    assert!(f.commands.len() > 200, "{} commands", f.commands.len());
    assert!(f
        .commands
        .iter()
        .all(|c| c.source() == Some(CommandSource::Explorer)));
    let biggest = f
        .commands
        .iter()
        .map(|c| c.vx.abs().max(c.vy.abs()).max(c.vz.abs()))
        .fold(0.0, f32::max);
    assert!(biggest > 0.2 && biggest <= 0.5, "largest command {biggest}");
    assert!(
        (2..=3).contains(&f.episodes.len()),
        "{} episodes",
        f.episodes.len()
    );

    // The log is a dataset as it is, and trains (its label given again is accepted).
    let check = run(Command::new(bin("train"))
        .args(["dataset", "check"])
        .arg(&log));
    assert!(check.contains("label [0.5], simulator"), "{check}");
    let model = tmp.path().join("explored.safetensors");
    run(Command::new(bin("train"))
        .arg("--data")
        .arg(&log)
        .args(["--label", "0.5"])
        .arg("--out")
        .arg(&model)
        .args([
            "--members",
            "2",
            "--hidden",
            "16,16",
            "--epochs",
            "3",
            "--batch",
            "64",
        ])
        .arg("--quiet"));

    // The planner loads it and plans from an observation.
    let obs = **flying.iter().find(|o| o.is_tracked()).unwrap();
    let c = plan_once(&model, obs, tmp.path());
    assert_eq!(c.source(), Some(CommandSource::Planner));

    assert!(harness::wait_for_no_leftovers(domain.prefix(), Duration::from_secs(3)).is_empty());
}

/// The command the latent planner flying `model` plans from `obs` (in lockstep, one tick).
fn plan_once(model: &Path, obs: PayloadObservation, dir: &Path) -> VelocityCommand {
    let planner_mission = dir.join("plan.toml");
    std::fs::write(
        &planner_mission,
        format!(
            "[model]\npath = {:?}\n\n[mpc_planner]\ncontroller = \"latent\"\npath = \"circle\"\n\
             population = 20\nelites = 4\niterations = 1\nparticles = 2\n",
            model.display().to_string()
        ),
    )
    .unwrap();
    let m = runtime::config::MissionFile::load(&planner_mission).unwrap();
    let cfg = mpc_planner::PlannerConfig::from_mission(&m).unwrap();
    let clock = runtime::config::ClockConfig {
        mode: runtime::config::ClockMode::Lockstep,
        ..m.clock().unwrap()
    };
    let mut node = mpc_planner::PlannerNode::new(cfg, 1, &clock).unwrap();
    let mut out = mpc_planner::PlannerOutputs::default();
    let tick = runtime::Tick {
        k: obs.header.step,
        now_ns: obs.header.stamp_ns,
        clock: runtime::config::ClockMode::Lockstep,
        period_ns: clock.period_ns(),
    };
    let inputs = mpc_planner::PlannerInputs {
        observation: Some(obs),
        latent: None,
    };
    runtime::Node::tick(&mut node, &tick, &inputs, &mut out).unwrap();
    out.command.expect("the planner planned")
}
