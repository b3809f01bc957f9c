//! The real sim_world binary against a planner played by the test, over the real bus.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;
use std::time::Duration;

use harness::{assert_domain_closes, write_mission, ChildGuard, TempDir};
use runtime::lockstep::{await_step, Awaited};
use runtime::{Bus, BusConfig, Shutdown};
use shared_types::topics::{PAYLOAD_OBSERVATION, SIM_GROUND_TRUTH, VELOCITY_COMMAND};
use shared_types::{TrackState, VelocityCommand, WireMessage};

const SIM_WORLD: &str = env!("CARGO_BIN_EXE_sim_world");

fn start(dir: &std::path::Path, prefix: &str, clock: &str, duration_s: f64) -> ChildGuard {
    let mission = write_mission(
        dir,
        prefix,
        &format!(
            "[clock]\n{clock}\n\n[sim_world]\nduration_s = {duration_s}\n\n[sim_world.world]\nwind_sigma_mps = 0.1\n"
        ),
    )
    .unwrap();
    let mut cmd = Command::new(SIM_WORLD);
    cmd.arg("--config").arg(&mission);
    ChildGuard::spawn("sim_world", &mut cmd).unwrap()
}

struct Flight {
    observations: Vec<String>,
    final_x_m: f32,
    summary: String,
}

/// Plays the planner for a lockstep run: answers every tick's observation with vx = 0.5,
/// except `skip`.
fn fly_lockstep(tag: &str, seed_dir: &TempDir, skip: Option<u64>, timeout_s: f64) -> Flight {
    let domain = harness::DomainGuard::new(tag);
    let prefix = domain.prefix().to_owned();
    let clock = format!("mode = \"lockstep\"\nlockstep_timeout_s = {timeout_s}");
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_planner").unwrap();
    // Subscribers first, then the command publisher (the lockstep start-up contract).
    let obs = bus.subscriber(PAYLOAD_OBSERVATION, 64).unwrap();
    let truth = bus.subscriber(SIM_GROUND_TRUTH, 64).unwrap();
    let mut commands = bus.publisher(VELOCITY_COMMAND).unwrap();
    let mut sim = start(seed_dir.path(), &prefix, &clock, 5.0);
    let shutdown = Shutdown::manual();
    let mut observations = Vec::new();
    let mut stale = 0;
    let mut final_x_m = f32::NAN;
    for k in 0..20 {
        let Awaited::Arrived(o) =
            await_step(&obs, k, Duration::from_secs(20), &shutdown, &mut stale).unwrap()
        else {
            panic!("no observation for tick {k}");
        };
        assert_eq!(o.header.step, k);
        observations.push(o.to_json());
        // Read while the publisher lives: a departed publisher's samples are reclaimed.
        if let Some(t) = truth.latest().unwrap() {
            final_x_m = t.drone_pos_m[0];
        }
        if Some(k) != skip {
            let mut c = VelocityCommand {
                vx: 0.5,
                obs_step: k,
                ..Default::default()
            };
            c.header.step = k;
            commands.send(c).unwrap();
        }
    }
    let mut lines = sim.stdout_lines().unwrap();
    let summary = lines.next().unwrap().unwrap();
    assert!(sim.wait_timeout(Duration::from_secs(10)).unwrap().success());
    drop((obs, truth, commands, bus));
    assert_domain_closes(&prefix);
    Flight {
        observations,
        final_x_m,
        summary,
    }
}

#[test]
fn a_lockstep_flight_follows_the_commands_and_reproduces_bit_for_bit() {
    let dir = TempDir::new("simworld").unwrap();
    let a = fly_lockstep("simworld_a", &dir, None, 2.0);
    assert_eq!(
        a.summary,
        "sim_world: 20 ticks, 0 missed command deadlines, 0 stale commands"
    );
    // 0.5 of 0.6 m/s to the right for 5 s, after the velocity loop's lag.
    assert!((1.0..1.6).contains(&a.final_x_m), "x = {}", a.final_x_m);
    let b = fly_lockstep("simworld_b", &dir, None, 2.0);
    assert_eq!(
        a.observations, b.observations,
        "same seed, same observations"
    );
    let first: serde_json::Value = serde_json::from_str(&a.observations[0]).unwrap();
    assert_eq!(
        first["track_state"],
        TrackState::Stable.to_wire(),
        "settled before tick 0"
    );
}

#[test]
fn a_missing_command_in_lockstep_is_a_missed_deadline_and_the_drone_hovers() {
    let dir = TempDir::new("simworld_miss").unwrap();
    let f = fly_lockstep("simworld_miss", &dir, Some(3), 0.3);
    assert_eq!(
        f.summary,
        "sim_world: 20 ticks, 1 missed command deadlines, 0 stale commands"
    );
}

#[test]
fn in_real_time_the_camera_runs_at_30_hz_and_silence_means_hover() {
    let dir = TempDir::new("simworld_rt").unwrap();
    let domain = harness::DomainGuard::new("simworld_rt");
    let prefix = domain.prefix().to_owned();
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_listener").unwrap();
    let obs = bus.subscriber(PAYLOAD_OBSERVATION, 256).unwrap();
    let truth = bus.subscriber(SIM_GROUND_TRUTH, 64).unwrap();
    let mut commands = bus.publisher(VELOCITY_COMMAND).unwrap();
    let mut sim = start(dir.path(), &prefix, "mode = \"realtime\"", 2.5);
    let mut lines = sim.stdout_lines().unwrap();
    let mut frames = 0;
    let mut last_frame_seq = None;
    let mut truths = Vec::new();
    // Commands count from when sim_world listens (it flies from its start).
    assert!(commands.wait_for_subscribers(1, Duration::from_secs(20)));
    let started = std::time::Instant::now();
    let mut next_command = Duration::ZERO;
    let mut k = 0;
    // Read while the publisher lives: a departed publisher's samples are reclaimed.
    let status = loop {
        // Commands (right at 0.5) for the first second, every 0.25 s, then silence.
        let t = started.elapsed();
        if t >= next_command && t < Duration::from_secs(1) {
            let now = runtime::monotonic_ns();
            let mut c = VelocityCommand {
                vx: 0.5,
                deadline_ns: now + 450_000_000,
                ..Default::default()
            };
            c.header.step = k;
            commands.send(c).unwrap();
            k += 1;
            next_command += Duration::from_millis(250);
        }
        obs.wait_wakeup(Duration::from_millis(20)).unwrap();
        obs.drain(|o| {
            frames += 1;
            if let Some(prev) = last_frame_seq {
                assert!(o.frame_seq > prev);
            }
            last_frame_seq = Some(o.frame_seq);
        })
        .unwrap();
        truth
            .drain(|t| truths.push((started.elapsed(), t)))
            .unwrap();
        if let Some(status) = sim.wait_timeout(Duration::ZERO) {
            break status;
        }
    };
    assert!(status.success());
    assert!((60..=90).contains(&frames), "{frames} frames in 2.5 s");
    // Flying right while commanded; hovering (velocity decayed) once the stream stopped.
    let vx_at = |s: f64| {
        truths
            .iter()
            .find(|(t, _)| t.as_secs_f64() >= s)
            .map(|(_, g)| g.drone_vel_mps[0])
            .unwrap()
    };
    assert!(vx_at(0.9) > 0.15, "commanded 0.3 m/s right: {}", vx_at(0.9));
    let last = truths.last().unwrap().1;
    assert!(
        last.drone_vel_mps[0].abs() < 0.05,
        "hovers after the silence: vx = {}",
        last.drone_vel_mps[0]
    );
    let summary = lines.next().unwrap().unwrap();
    let missed: u64 = summary
        .split(", ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(missed, 1, "one stop of the command stream: {summary}");
    drop((obs, truth, commands, bus));
    assert_domain_closes(&prefix);
}

/// Runs sim_world on a mission of `sections`; whether it succeeded, and its stderr.
fn try_mission(dir: &std::path::Path, prefix: &str, sections: &str) -> (bool, String) {
    let mission = write_mission(dir, prefix, sections).unwrap();
    let out = Command::new(SIM_WORLD)
        .arg("--config")
        .arg(&mission)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_bad_world_parameter_is_named() {
    let dir = TempDir::new("simworld_bad").unwrap();
    let domain = harness::DomainGuard::new("simworld_bad");
    let (ok, err) = try_mission(
        dir.path(),
        domain.prefix(),
        "[sim_world]\nduration_s = 1.0\n[sim_world.world.drone]\ntau_v_s = -1.0\n",
    );
    assert!(!ok);
    assert!(
        err.contains("sim_world.world") && err.contains("tau_v_s"),
        "{err}"
    );
    let (ok, err) = try_mission(
        dir.path(),
        domain.prefix(),
        "[sim_world]\nduration_s = 1.0\n[sim_world.world.drone]\ntau_vs = 0.3\n",
    );
    assert!(!ok);
    assert!(err.contains("sim_world.world.drone.tau_vs"), "{err}");
}

/// `sim_world --config mission collect --quiet --out-dir out` with `args`.
fn collect_on(
    mission: &std::path::Path,
    out: &std::path::Path,
    args: &[&str],
) -> std::process::Output {
    Command::new(SIM_WORLD)
        .arg("--config")
        .arg(mission)
        .args(["collect", "--quiet", "--out-dir"])
        .arg(out)
        .args(args)
        .output()
        .unwrap()
}

/// 3 episodes of 20 ticks on a mission of the ideal rig written into `dir`, with `extra`.
fn collect(dir: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mission = write_mission(dir, "lft_collect_", "[sim_world]\nduration_s = 1.0\n").unwrap();
    let args = [&["--episodes", "3", "--ticks", "20"][..], extra].concat();
    collect_on(&mission, out, &args)
}

/// Every message of a dataset as (topic, JSON), in file order.
fn messages(path: &std::path::Path) -> (Vec<(String, String)>, flight_log::LogSummary) {
    let mut all = Vec::new();
    let summary = flight_log::read_log(path, |m| {
        all.push((
            m.topic.to_owned(),
            String::from_utf8_lossy(m.data).into_owned(),
        ))
    })
    .unwrap();
    (all, summary)
}

#[test]
fn collect_writes_a_labelled_reproducible_dataset_per_string_length() {
    let dir = TempDir::new("collect").unwrap();
    let out = dir.path().join("data");
    let run = collect(dir.path(), &out, &[]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for (cm, label) in [(18, "-1"), (30, "1")] {
        let path = out.join(format!("collect-{cm}cm-seed7.mcap"));
        let (msgs, summary) = messages(&path);
        assert!(summary.complete);
        assert_eq!(summary.count(PAYLOAD_OBSERVATION.info.name), 60);
        assert_eq!(summary.count(VELOCITY_COMMAND.info.name), 60);
        assert_eq!(
            summary.count("latent_flight/task_event"),
            3,
            "one per episode"
        );
        let dataset = &summary.metadata["dataset"];
        assert_eq!(dataset["latent"], label);
        let length: f64 = dataset["string_length_m"].parse().unwrap();
        assert_eq!(length, f64::from(cm) / 100.0);
        // Commands stay within ±0.8 of the range.
        for (topic, json) in &msgs {
            if topic == VELOCITY_COMMAND.info.name {
                let v: serde_json::Value = serde_json::from_str(json).unwrap();
                for axis in ["vx", "vy", "vz"] {
                    let c = v[axis].as_f64().unwrap();
                    assert!(c.abs() <= 0.8 + 1e-6, "{axis} = {c}");
                }
            }
        }
    }
    // The same seed writes the same messages; an existing dataset is not overwritten.
    let again = collect(dir.path(), &out, &[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let first = messages(&out.join("collect-30cm-seed7.mcap")).0;
    let again = collect(dir.path(), &out, &["--force"]);
    assert!(again.status.success());
    assert_eq!(messages(&out.join("collect-30cm-seed7.mcap")).0, first);
    let other = collect(dir.path(), &out, &["--force", "--seed", "8"]);
    assert!(other.status.success());
    assert_ne!(messages(&out.join("collect-30cm-seed8.mcap")).0, first);
}

#[test]
fn collect_rejects_lengths_without_labels() {
    let dir = TempDir::new("collect_bad").unwrap();
    let run = collect(
        dir.path(),
        &dir.path().join("d"),
        &["--lengths-m", "0.18,0.24,0.30"],
    );
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("one label per length"));
}

#[test]
fn collect_quad_writes_a_labelled_dataset_per_payload_mass() {
    let dir = TempDir::new("collect_quad").unwrap();
    let mission =
        write_mission(dir.path(), "lft_cquad_", "[sim_world]\nduration_s = 1.0\n").unwrap();
    let out = dir.path().join("data");
    let run = Command::new(SIM_WORLD)
        .arg("--config")
        .arg(&mission)
        .args([
            "collect-quad",
            "--episodes",
            "2",
            "--steps",
            "30",
            "--quiet",
        ])
        .args(["--masses-kg", "0,0.1", "--labels", "-1,1", "--out-dir"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mut speeds = Vec::new();
    for (grams, label) in [(0, "-1"), (100, "1")] {
        let (msgs, summary) = messages(&out.join(format!("collect-quad-{grams}g-seed7.mcap")));
        assert_eq!(summary.count("latent_flight/sim_quadcopter"), 60);
        assert_eq!(summary.metadata["dataset"]["latent"], label);
        let mut peak: f64 = 0.0;
        for (topic, json) in &msgs {
            if topic == "latent_flight/sim_quadcopter" {
                let v: serde_json::Value = serde_json::from_str(json).unwrap();
                assert_eq!(
                    v["payload_mass_kg"].as_f64().unwrap(),
                    f64::from(grams) / 1000.0
                );
                let vel = &v["vel_mps"];
                let s = (0..3)
                    .map(|i| vel[i].as_f64().unwrap().powi(2))
                    .sum::<f64>()
                    .sqrt();
                peak = peak.max(s);
            }
        }
        speeds.push(peak);
    }
    // The same random set-points, but the heavier vehicle flies a different course.
    assert!((speeds[0] - speeds[1]).abs() > 0.01, "{speeds:?}");
}

#[test]
fn overlapping_link_fault_windows_are_refused_by_name() {
    let dir = TempDir::new("simworld_overlap").unwrap();
    let domain = harness::DomainGuard::new("simworld_overlap");
    let run = |windows: &str| {
        let link = "[sim_world]\nduration_s = 1.0\n[sim_world.link]\nlisten = \"127.0.0.1:0\"\n";
        try_mission(dir.path(), domain.prefix(), &format!("{link}{windows}"))
    };
    // A whole-flight window (no bounds) and a burst inside it: which one holds is ambiguous.
    let (ok, err) = run("[[sim_world.link.faults]]\nloss_pct = 20.0\n\
         [[sim_world.link.faults]]\nfrom_s = 3.0\nto_s = 4.0\nsilent = true\n");
    assert!(!ok);
    assert!(
        err.contains("sim_world.link.faults[1]")
            && err.contains("overlaps sim_world.link.faults[0]"),
        "{err}"
    );
    let (ok, err) = run("[[sim_world.link.faults]]\nfrom_s = 3.0\nto_s = 2.0\n");
    assert!(!ok);
    assert!(err.contains("sim_world.link.faults[0]"), "{err}");
}

/// `sim_world collect` (2 episodes of 30 ticks, seed 1) on the mission at `mission`.
fn collect_with(mission: &std::path::Path, out: &std::path::Path) -> Vec<(String, String)> {
    let args = [
        "--episodes",
        "2",
        "--ticks",
        "30",
        "--seed",
        "1",
        "--lengths-m",
        "0.3",
    ];
    let run = collect_on(mission, out, &[&args[..], &["--labels", "1"]].concat());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{}: {err}", mission.display());
    messages(&out.join("collect-30cm-seed1.mcap")).0
}

#[test]
fn the_default_mission_with_every_effect_off_flies_as_config_ideal() {
    let dir = TempDir::new("rig_off").unwrap();
    let root = harness::workspace_root();
    let off = dir.path().join("off.toml");
    let all_off = harness::calibrate::all_effects_off();
    harness::mission_patch::write_patched(&root.join("config/default.toml"), &all_off, &off)
        .unwrap();
    let ideal = collect_with(&root.join("config/ideal.toml"), &dir.path().join("ideal"));
    assert_eq!(collect_with(&off, &dir.path().join("off")), ideal);
    let realistic = collect_with(&root.join("config/default.toml"), &dir.path().join("real"));
    assert_ne!(
        realistic, ideal,
        "the default mission flies the realistic rig"
    );
}

#[test]
fn an_unknown_rig_and_a_payload_too_heavy_for_the_motors_are_refused_by_name() {
    let dir = TempDir::new("rig_bad").unwrap();
    let domain = harness::DomainGuard::new("rig_bad");
    let (ok, err) = try_mission(
        dir.path(),
        domain.prefix(),
        "[sim_world]\nduration_s = 1.0\nrig = \"lab\"\n",
    );
    assert!(!ok);
    assert!(
        err.contains("sim_world.rig") && err.contains("lab"),
        "{err}"
    );
    let (ok, err) = try_mission(
        dir.path(),
        domain.prefix(),
        "[sim_world]\nduration_s = 1.0\nrig = \"realistic\"\n\
         [sim_world.world.drone]\npayload_mass_kg = 0.09\n",
    );
    assert!(!ok);
    assert!(err.contains("cannot lift a 90 g payload"), "{err}");
}

#[test]
fn collect_draws_the_task_family_with_two_dimensional_labels() {
    let dir = TempDir::new("collect_family").unwrap();
    let out = dir.path().join("data");
    let run = collect(
        dir.path(),
        &out,
        &["--tasks", "family", "--family-tasks", "4"],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mut files: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 4, "{files:?}");
    let mut lengths = Vec::new();
    for f in &files {
        let (msgs, summary) = messages(f);
        let d = &summary.metadata["dataset"];
        let label: Vec<f64> = d["latent"].split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(label.len(), 2, "{f:?}");
        let (l, m): (f64, f64) = (
            d["string_length_m"].parse().unwrap(),
            d["payload_mass_kg"].parse().unwrap(),
        );
        assert!(
            (0.10..=0.50).contains(&l) && (0.005..=0.040).contains(&m),
            "{l} {m}"
        );
        assert!((label[0] - (2.0 * (l - 0.10) / 0.40 - 1.0)).abs() < 1e-5);
        assert!((label[1] - (2.0 * (m - 0.005) / 0.035 - 1.0)).abs() < 1e-5);
        // The truth of every tick carries the task.
        let truth = msgs
            .iter()
            .find(|(t, _)| t == SIM_GROUND_TRUTH.info.name)
            .map(|(_, j)| serde_json::from_str::<serde_json::Value>(j).unwrap())
            .unwrap();
        assert!((truth["payload_mass_kg"].as_f64().unwrap() - m).abs() < 1e-6);
        assert_eq!(truth["latent_dims"], 2);
        lengths.push(l);
    }
    lengths.sort_by(f64::total_cmp);
    // A Latin hypercube: one task in each quarter of the lengths.
    for (i, l) in lengths.iter().enumerate() {
        let q = ((l - 0.10) / 0.10).floor() as usize;
        assert_eq!(q.min(3), i, "{lengths:?}");
    }
}

#[test]
fn collect_empty_labels_the_drone_without_payload_on_the_familys_scale() {
    let dir = TempDir::new("collect_empty").unwrap();
    let out = dir.path().join("data");
    let run = collect(dir.path(), &out, &["--tasks", "empty"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (msgs, summary) = messages(&out.join("collect-empty-seed7.mcap"));
    let d = &summary.metadata["dataset"];
    assert_eq!(d["payload_mass_kg"].parse::<f64>().unwrap(), 0.0);
    // 0 cm and 0 g on the scale that maps 10–50 cm and 5–40 g to ±1.
    let label: Vec<f64> = d["latent"].split(',').map(|x| x.parse().unwrap()).collect();
    assert!((label[0] + 1.5).abs() < 1e-6, "{label:?}");
    assert!(
        (label[1] + 1.0 + 2.0 * 0.005 / 0.035).abs() < 1e-6,
        "{label:?}"
    );
    let truth = msgs
        .iter()
        .find(|(t, _)| t == SIM_GROUND_TRUTH.info.name)
        .map(|(_, j)| serde_json::from_str::<serde_json::Value>(j).unwrap())
        .unwrap();
    assert_eq!(truth["payload_mass_kg"].as_f64().unwrap(), 0.0);
    assert_eq!(truth["latent_dims"], 2);
}
