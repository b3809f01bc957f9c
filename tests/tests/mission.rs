//! The whole process set in lockstep — sim_world, latent_estimator, mpc_planner, logger —
//! spawned as real binaries by launch.sh on a unique prefix, with a model trained here.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use harness::{bin_dir, workspace_root, DomainGuard, TempDir};

/// A small latent model trained here (`harness::small_model`).
fn model(dir: &Path) -> PathBuf {
    harness::small_model(dir).unwrap()
}

fn mission(dir: &Path, prefix: &str, model: &Path, seconds: f64, world: &str) -> PathBuf {
    let iox = workspace_root().join("config/iceoryx2.toml");
    let text = format!(
        r#"[launch]
processes = ["logger", "latent_estimator", "mpc_planner", "sim_world"]
seed = 5

[bus]
prefix = "{prefix}"
iceoryx2_config = "{iox}"

[clock]
mode = "lockstep"

[logger]
dir = "logs"
flush_period_s = 1.0

[sim_world]
duration_s = {seconds}

[sim_world.world]
start_pos_m = [0.45, 0.0, 1.35]
{world}

[model]
path = "{model}"

[latent_estimator]

[mpc_planner]
controller = "latent"
path = "circle"
population = 100
elites = 10
iterations = 3
"#,
        iox = iox.display(),
        model = model.display()
    );
    let path = dir.join(format!("{prefix}mission.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs the mission; returns every message as (topic, JSON) and the summary.
fn fly(config: &Path) -> (Vec<(String, serde_json::Value)>, flight_log::LogSummary) {
    let out = Command::new(workspace_root().join("scripts/launch.sh"))
        .arg("--config")
        .arg(config)
        .arg("--no-build")
        .env("LF_BIN_DIR", bin_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = stdout
        .lines()
        .find_map(|l| l.strip_prefix("log: "))
        .expect("log: line");
    let mut messages = Vec::new();
    let summary = flight_log::read_log(Path::new(log), |m| {
        messages.push((m.topic.to_owned(), serde_json::from_slice(m.data).unwrap()));
    })
    .unwrap();
    (messages, summary)
}

#[test]
fn a_lockstep_circle_holds_every_topic_one_command_per_tick_and_reproduces() {
    let tmp = TempDir::new("mission").unwrap();
    let model = model(tmp.path());
    let ticks = 240u64; // 60 s
    let a = DomainGuard::new("mission_a");
    let (msgs, summary) = fly(&mission(tmp.path(), a.prefix(), &model, 60.0, ""));
    assert!(summary.complete);
    for topic in [
        "latent_flight/payload_observation",
        "latent_flight/drone_telemetry",
        "latent_flight/velocity_command",
        "latent_flight/latent_estimate",
        "latent_flight/plan_diagnostics",
        "latent_flight/waypoints",
        "latent_flight/sim_ground_truth",
    ] {
        assert_eq!(summary.count(topic), ticks, "{topic}: {summary}");
    }
    assert!(summary.count("latent_flight/health") > 4);
    // One command per tick, in order, from the planner, none missed.
    let steps: Vec<u64> = msgs
        .iter()
        .filter(|(t, _)| t == "latent_flight/velocity_command")
        .map(|(_, v)| v["header"]["step"].as_u64().unwrap())
        .collect();
    assert_eq!(steps, (0..ticks).collect::<Vec<_>>());
    for (t, v) in &msgs {
        if t == "latent_flight/health" {
            assert_eq!(v["missed_deadlines"], 0, "{v}");
        }
        if t == "latent_flight/plan_diagnostics" && v["iterations"].as_u64() == Some(3) {
            // The predicted payload path: now and the 5 planned ticks.
            assert_eq!(v["path_len"], 6, "{v}");
        }
    }
    // The flight follows the circle: mean pixel error once started.
    let mut goal: BTreeMap<u64, (f64, f64, bool)> = BTreeMap::new();
    for (t, v) in &msgs {
        if t == "latent_flight/waypoints" {
            goal.insert(
                v["header"]["step"].as_u64().unwrap(),
                (
                    v["u_px"][0].as_f64().unwrap(),
                    v["v_px"][0].as_f64().unwrap(),
                    v["started"] == 1,
                ),
            );
        }
    }
    let mut errors = Vec::new();
    for (t, v) in &msgs {
        if t == "latent_flight/payload_observation" && v["track_state"] == 2 {
            let k = v["header"]["step"].as_u64().unwrap();
            if let Some(&(gu, gv, true)) = goal.get(&k) {
                errors.push(
                    (v["u_px"].as_f64().unwrap() - gu).hypot(v["v_px"].as_f64().unwrap() - gv),
                );
            }
        }
    }
    assert!(
        errors.len() > 150,
        "started late: {} ticks on the path",
        errors.len()
    );
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean < 40.0, "mean tracking error {mean:.1} px");

    // The same seed: identical payloads.
    let b = DomainGuard::new("mission_b");
    let (again, _) = fly(&mission(tmp.path(), b.prefix(), &model, 60.0, ""));
    assert_same_flight(&msgs, &again);
}

type Messages = [(String, serde_json::Value)];

/// Two flights of one seed carry the same messages, wall-clock fields aside (health, plan
/// time, the processes' log lines, the derived channels' stamps).
fn assert_same_flight(a: &Messages, b: &Messages) {
    let strip = |m: &Messages| -> Vec<(String, serde_json::Value)> {
        m.iter()
            .filter(|(t, _)| {
                ![
                    "latent_flight/health",
                    "latent_flight/log",
                    flight_log::foxglove::LOG_CHANNEL.topic,
                ]
                .contains(&t.as_str())
            })
            .map(|(t, v)| {
                let mut v = v.clone();
                if let Some(o) = v.as_object_mut() {
                    o.remove("plan_time_ms");
                    o.remove("timestamp");
                }
                (t.clone(), v)
            })
            .collect()
    };
    let (x, y) = (strip(a), strip(b));
    assert_eq!(x.len(), y.len());
    // Compare in per-topic order (the logger interleaves topics as they arrive).
    for topic in [
        "latent_flight/payload_observation",
        "latent_flight/velocity_command",
        "latent_flight/latent_estimate",
        "latent_flight/sim_ground_truth",
        // The logger's derived plot channel pairs each tick's waypoints with its
        // observation, whatever order it drained them in.
        flight_log::foxglove::TRACKING_ERROR_CHANNEL.topic,
    ] {
        let pick = |m: &[(String, serde_json::Value)]| {
            m.iter()
                .filter(|(t, _)| t == topic)
                .map(|(_, v)| v.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(pick(&x), pick(&y), "{topic} differs between runs");
    }
}

#[test]
fn a_blob_lost_for_3_s_means_hover_and_no_latent_update_then_recovery() {
    let tmp = TempDir::new("occlusion").unwrap();
    let model = model(tmp.path());
    let d = DomainGuard::new("occlusion");
    // World time includes 1 s of settling: the blob is hidden over ticks 20..32.
    let (msgs, summary) = fly(&mission(
        tmp.path(),
        d.prefix(),
        &model,
        16.0,
        "occlusions = [[6.0, 9.0]]",
    ));
    assert!(summary.complete);
    let by_step = |topic: &str| -> BTreeMap<u64, serde_json::Value> {
        msgs.iter()
            .filter(|(t, _)| t == topic)
            .map(|(_, v)| (v["header"]["step"].as_u64().unwrap(), v.clone()))
            .collect()
    };
    let obs = by_step("latent_flight/payload_observation");
    let cmd = by_step("latent_flight/velocity_command");
    let est = by_step("latent_flight/latent_estimate");
    let lost: Vec<u64> = obs
        .iter()
        .filter(|(_, o)| o["track_state"] == 0)
        .map(|(&k, _)| k)
        .collect();
    assert!(lost.len() >= 10, "untracked ticks {lost:?}");
    assert!(lost.iter().all(|k| (20..=33).contains(k)), "{lost:?}");
    for k in &lost {
        // Hover, marked as the failsafe's.
        let c = &cmd[k];
        assert_eq!(c["source"], 1, "tick {k}: {c}");
        for axis in ["vx", "vy", "vz"] {
            assert_eq!(c[axis], 0.0, "tick {k}: {c}");
        }
        // No latent update: no inference steps, the posterior as it was.
        let (e, before) = (&est[k], &est[&(k - 1)]);
        assert_eq!(e["inference_steps"], 0, "tick {k}: {e}");
        assert_eq!(e["mean"], before["mean"], "tick {k}");
        assert_eq!(e["sigma"], before["sigma"], "tick {k}");
    }
    // The path's clock stops while the planner hovers blind: every lost tick keeps the
    // waypoint of the tick before the outage, and the path resumes from it.
    let goal = by_step("latent_flight/waypoints");
    let index = |k: u64| goal[&k]["index"].as_u64().unwrap();
    let (first, last) = (*lost.iter().min().unwrap(), *lost.iter().max().unwrap());
    for &k in &lost {
        assert_eq!(
            index(k),
            index(first - 1),
            "tick {k}: the path moved on while blind"
        );
    }
    assert!(
        index(last + 3) <= index(first - 1) + 3,
        "the path jumped ahead"
    );
    // Recovery: planned commands and inference again once the blob is back, and the payload
    // back near its waypoints by the end.
    let back = last + 3;
    assert!((back..back + 8).all(|k| cmd[&k]["source"] == 0));
    assert!((back..back + 8).all(|k| est[&k]["inference_steps"].as_u64().unwrap() > 0));
    let error = |k: u64| {
        let (o, w) = (&obs[&k], &goal[&k]);
        (o["u_px"].as_f64().unwrap() - w["u_px"][0].as_f64().unwrap())
            .hypot(o["v_px"].as_f64().unwrap() - w["v_px"][0].as_f64().unwrap())
    };
    // Back on the path within 3 s of the outage's end (the chaos issue's bound): the last
    // four ticks of those 3 s under 15 px.
    let after: Vec<f64> = (last + 1..last + 13).map(error).collect();
    assert!(
        after[8..].iter().all(|e| *e < 15.0),
        "tracking error per tick after the outage {after:.1?}"
    );
    let errors: Vec<f64> = (56..64)
        .filter(|k| obs[k]["track_state"] == 2)
        .map(error)
        .collect();
    assert!(errors.len() >= 6);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        mean < 40.0,
        "tracking error after the recovery {mean:.1} px"
    );
}

/// A lockstep mission of logger, PID planner on `path` and sim_world for `seconds`, with
/// `sim_world_extra` (sub-tables of `[sim_world]`) in between.
fn pid_lockstep(
    dir: &Path,
    prefix: &str,
    seconds: f64,
    path: &str,
    sim_world_extra: &str,
) -> PathBuf {
    let iox = workspace_root().join("config/iceoryx2.toml");
    let cfg = dir.join("pid.toml");
    std::fs::write(
        &cfg,
        format!(
            "[launch]\nprocesses = [\"logger\", \"mpc_planner\", \"sim_world\"]\nseed = 2\n\n\
             [bus]\nprefix = \"{prefix}\"\niceoryx2_config = \"{}\"\n\n[clock]\nmode = \"lockstep\"\n\n\
             [logger]\ndir = \"logs\"\nflush_period_s = 1.0\n\n[sim_world]\nduration_s = {seconds:?}\n\n\
             {sim_world_extra}[mpc_planner]\ncontroller = \"pid\"\npath = \"{path}\"\n",
            iox.display()
        ),
    )
    .unwrap();
    cfg
}

#[test]
fn a_fast_lockstep_flight_loses_nothing_in_the_log() {
    // PID plans in microseconds: sim_world flies 40 ticks and exits within milliseconds,
    // before the logger may have read its last messages (iceoryx2 reclaims a departed
    // publisher's samples). The processes linger so that nothing is lost.
    let tmp = TempDir::new("fast").unwrap();
    let d = DomainGuard::new("fast");
    let cfg = pid_lockstep(tmp.path(), d.prefix(), 10.0, "circle", "");
    let (_, summary) = fly(&cfg);
    for topic in [
        "latent_flight/payload_observation",
        "latent_flight/drone_telemetry",
        "latent_flight/sim_ground_truth",
        "latent_flight/velocity_command",
    ] {
        assert_eq!(summary.count(topic), 40, "{topic}: {summary}");
    }
}

#[test]
fn payload_events_change_the_world_at_their_tick_and_are_announced_first() {
    let tmp = TempDir::new("events").unwrap();
    let d = DomainGuard::new("events");
    let cfg = pid_lockstep(
        tmp.path(),
        d.prefix(),
        6.0,
        "hover",
        "[[sim_world.payload_events]]\nat_s = 2.0\nkind = \"pickup\"\nstring_length_m = 0.3\n\
         payload_mass_kg = 0.02\nlatent = [1.0]\n\n\
         [[sim_world.payload_events]]\nat_s = 4.1\nkind = \"dropoff\"\nlatent = [-2.0]\n\n\
         [sim_world.world]\nlatent = [-2.0]\n\n[sim_world.world.drone]\nstring_length_m = 0.0\n\
         payload_mass_kg = 0.0\n\n",
    );
    let (msgs, _) = fly(&cfg);
    let events: Vec<(u64, u64, u64)> = msgs
        .iter()
        .filter(|(t, _)| t == "latent_flight/task_event")
        .map(|(_, v)| {
            (
                v["header"]["step"].as_u64().unwrap(),
                v["kind"].as_u64().unwrap(),
                v["task_epoch"].as_u64().unwrap(),
            )
        })
        .collect();
    // 2.0 s = tick 8; 4.1 s → the first tick from then, 17.
    assert_eq!(events, [(8, 2, 1), (17, 3, 2)]);
    let truth: BTreeMap<u64, (u64, f64)> = msgs
        .iter()
        .filter(|(t, _)| t == "latent_flight/sim_ground_truth")
        .map(|(_, v)| {
            (
                v["header"]["step"].as_u64().unwrap(),
                (
                    v["payload_attached"].as_u64().unwrap(),
                    v["latent"][0].as_f64().unwrap(),
                ),
            )
        })
        .collect();
    assert_eq!(truth[&7], (0, -2.0));
    assert_eq!(truth[&8], (1, 1.0), "the change is in tick 8's truth");
    assert_eq!(truth[&16], (1, 1.0));
    assert_eq!(truth[&17], (0, -2.0));
}
