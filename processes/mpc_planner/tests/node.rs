//! The planner's logic in process: its node ticked by hand, no bus, no binary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mpc_planner::{PlannerConfig, PlannerInputs, PlannerNode, PlannerOutputs};
use runtime::config::{ClockConfig, ClockMode, MissionFile};
use runtime::{Node, Tick};
use shared_types::{CommandSource, PayloadObservation, TrackState};

const PERIOD_NS: u64 = 250_000_000;

fn planner(extra: &str, mode: ClockMode) -> PlannerNode {
    let text = format!(
        "[launch]\nprocesses = []\nseed = 1\n\n[bus]\nprefix = \"unused_\"\n\n\
         [mpc_planner]\ncontroller = \"pid\"\npath = \"circle\"\n{extra}\n"
    );
    let mission = MissionFile::parse("mission.toml".into(), text).unwrap();
    let cfg = PlannerConfig::from_mission(&mission).unwrap();
    let clock = ClockConfig {
        mode,
        ..ClockConfig::default()
    };
    PlannerNode::new(cfg, 1, &clock).unwrap()
}

fn observation(step: u64, stamp_ns: u64, state: TrackState) -> PayloadObservation {
    let mut o = PayloadObservation {
        frame_seq: 100 + step,
        u_px: 400.0,
        v_px: 200.0,
        area_px: 900.0,
        track_state: state.to_wire(),
        ..Default::default()
    };
    o.header.step = step;
    o.header.stamp_ns = stamp_ns;
    o
}

fn tick(
    node: &mut PlannerNode,
    k: u64,
    now_ns: u64,
    mode: ClockMode,
    obs: Option<PayloadObservation>,
) -> PlannerOutputs {
    let inputs = PlannerInputs {
        observation: obs,
        latent: None,
    };
    let mut out = PlannerOutputs::default();
    let t = Tick {
        k,
        now_ns,
        clock: mode,
        period_ns: PERIOD_NS,
    };
    node.tick(&t, &inputs, &mut out).unwrap();
    out
}

#[test]
fn lockstep_command_k_answers_observation_k_and_untracked_before_the_path_is_a_hover() {
    let mut node = planner("", ClockMode::Lockstep);
    let lost = observation(0, 1_000, TrackState::None);
    let out = tick(&mut node, 0, 1_000, ClockMode::Lockstep, Some(lost));
    let c = out.command.unwrap();
    assert_eq!(c.source, CommandSource::Failsafe.to_wire());
    assert_eq!([c.vx, c.vy, c.vz], [0.0; 3]);
    assert!(
        out.waypoints.is_none() && out.diagnostics.is_none(),
        "no path yet"
    );

    let seen = observation(1, 2_000, TrackState::Stable);
    let out = tick(&mut node, 1, 2_000, ClockMode::Lockstep, Some(seen));
    let c = out.command.unwrap();
    assert_eq!(c.source, CommandSource::Planner.to_wire());
    assert_eq!((c.header.step, c.obs_step, c.obs_frame_seq), (1, 1, 101));
    assert_eq!(c.header.stamp_ns, 2_000, "stamped with the simulated time");
    assert_eq!(c.deadline_ns, 2_000 + PERIOD_NS);
    assert_ne!(
        [c.vx, c.vy],
        [0.0; 2],
        "the payload is off the path's start: it moves"
    );
    let wp = out.waypoints.unwrap();
    assert_eq!(wp.header.step, 1);
    assert!(wp.count > 0);
    assert_eq!(out.diagnostics.unwrap().header.step, 1);
}

#[test]
fn realtime_an_old_observation_is_flown_blind_and_out_of_sight_too_long_stops_commanding() {
    let mut node = planner("blind_land_after_s = 1.0", ClockMode::Realtime);
    let t0 = 1_000 * PERIOD_NS;
    let out = tick(
        &mut node,
        1_000,
        t0,
        ClockMode::Realtime,
        Some(observation(1_000, t0, TrackState::Stable)),
    );
    let c = out.command.unwrap();
    assert_eq!(c.source, CommandSource::Planner.to_wire());
    // The deadline: the next tick, the plan budget (150 ms) and a fifth of a period.
    assert_eq!(c.deadline_ns, t0 + PERIOD_NS + 150_000_000 + PERIOD_NS / 5);

    // No new frame: the held one is one period old, still a picture of now; then too old.
    let out = tick(&mut node, 1_001, t0 + PERIOD_NS, ClockMode::Realtime, None);
    assert_eq!(
        out.command.unwrap().source,
        CommandSource::Planner.to_wire()
    );
    let out = tick(
        &mut node,
        1_002,
        t0 + 2 * PERIOD_NS,
        ClockMode::Realtime,
        None,
    );
    let c = out.command.unwrap();
    assert_eq!(
        c.source,
        CommandSource::Failsafe.to_wire(),
        "planned blind: hover"
    );
    assert_eq!(node.status().unusable, 1);
    assert!(!node.status().degraded);

    // Out of sight for more than 1 s: no command at all, and degraded.
    let mut k = 1_003;
    while k < 1_008 {
        tick(&mut node, k, k * PERIOD_NS, ClockMode::Realtime, None);
        k += 1;
    }
    assert!(tick(&mut node, k, k * PERIOD_NS, ClockMode::Realtime, None)
        .command
        .is_none());
    assert!(node.status().degraded);
    // In sight again: commanding.
    let back = observation(k + 1, (k + 1) * PERIOD_NS, TrackState::Stable);
    let out = tick(
        &mut node,
        k + 1,
        (k + 1) * PERIOD_NS,
        ClockMode::Realtime,
        Some(back),
    );
    assert_eq!(
        out.command.unwrap().source,
        CommandSource::Planner.to_wire()
    );
    assert!(!node.status().degraded);
}

#[test]
fn a_plan_budget_not_shorter_than_the_period_is_refused_in_real_time_only() {
    let text = "[launch]\nprocesses = []\nseed = 1\n\n[bus]\nprefix = \"unused_\"\n\n\
                [mpc_planner]\ncontroller = \"pid\"\npath = \"circle\"\nbudget_ms = 250\n";
    let mission = MissionFile::parse("mission.toml".into(), text.into()).unwrap();
    let cfg = PlannerConfig::from_mission(&mission).unwrap();
    let realtime = ClockConfig::default();
    let e = PlannerNode::new(cfg.clone(), 1, &realtime).err().unwrap();
    assert!(e.to_string().contains("mpc_planner.budget_ms = 250"), "{e}");
    let lockstep = ClockConfig {
        mode: ClockMode::Lockstep,
        ..ClockConfig::default()
    };
    assert!(PlannerNode::new(cfg, 1, &lockstep).is_ok());
}
