//! The simulator's lockstep flight as a node, in process (no bus): tick k publishes what the
//! camera and the drone give at k, tick k + 1 flies command k, a command that never came is
//! a hover and counted, payload events come at their tick, and the flight ends on time.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use runtime::config::{ClockMode, MissionFile};
use runtime::{Node, Tick};
use shared_types::VelocityCommand;
use sim::SimWorld;
use sim_world::config::SimWorldConfig;
use sim_world::world_node::{WorldInputs, WorldNode, WorldOutputs};

const PERIOD_S: f64 = 0.25;

fn config(extra: &str) -> SimWorldConfig {
    let text = format!(
        "[launch]\nprocesses = []\nseed = 1\n\n[bus]\nprefix = \"unused_\"\n\n\
         [sim_world]\nduration_s = 1.0\nrig = \"ideal\"\n{extra}"
    );
    let mission = MissionFile::parse("mission.toml".into(), text).unwrap();
    SimWorldConfig::from_mission(&mission).unwrap()
}

fn tick(node: &mut WorldNode<'_>, k: u64, command: Option<[f32; 3]>) -> WorldOutputs {
    let inputs = WorldInputs {
        command: command.map(|[vx, vy, vz]| {
            let mut c = VelocityCommand {
                vx,
                vy,
                vz,
                ..Default::default()
            };
            c.header.step = k.saturating_sub(1);
            c
        }),
    };
    let mut out = WorldOutputs::default();
    let t = Tick {
        k,
        now_ns: k * 250_000_000,
        clock: ClockMode::Lockstep,
        period_ns: 250_000_000,
    };
    node.tick(&t, &inputs, &mut out).unwrap();
    out
}

#[test]
fn each_tick_flies_the_previous_command_then_publishes_and_the_flight_ends_after_its_ticks() {
    let cfg = config("");
    let world = SimWorld::new(cfg.world.clone(), 1).unwrap();
    let mut node = WorldNode::new(&cfg, world, PERIOD_S);
    let first = tick(&mut node, 0, None);
    let (o0, t0) = (first.observation.unwrap(), first.truth.unwrap());
    assert_eq!((o0.header.step, t0.header.step), (0, 0));
    assert!(first.telemetry.is_some() && first.task.is_empty());
    // Command 0 (up, 0.5 m/s) flies for tick 1: the drone climbs.
    let second = tick(&mut node, 1, Some([0.0, 0.0, 0.5]));
    let t1 = second.truth.unwrap();
    assert_eq!(t1.header.step, 1);
    assert!(t1.drone_pos_m[2] > t0.drone_pos_m[2], "{t0:?} → {t1:?}");
    // No command 1: a hover, counted.
    tick(&mut node, 2, None);
    assert_eq!(node.summary().missed, 1);
    tick(&mut node, 3, Some([0.0; 3]));
    assert!(!node.finished());
    // 1 s is 4 ticks: tick 4 flies command 3 and ends the flight, publishing nothing.
    let last = tick(&mut node, 4, Some([0.0; 3]));
    assert!(node.finished());
    assert!(last.observation.is_none() && last.truth.is_none());
    assert_eq!(node.summary().ticks, 4);
}

#[test]
fn payload_events_are_announced_at_their_tick_before_its_observation_and_change_the_world() {
    let cfg = config(
        "\n[[sim_world.payload_events]]\nat_s = 0.5\nkind = \"pickup\"\nstring_length_m = 0.18\n\
         payload_mass_kg = 0.02\nlatent = [-1.0]\n",
    );
    let world = SimWorld::new(cfg.world.clone(), 1).unwrap();
    let mut node = WorldNode::new(&cfg, world, PERIOD_S);
    for k in 0..4 {
        let out = tick(&mut node, k, (k > 0).then_some([0.0; 3]));
        let truth = out.truth.unwrap();
        match k {
            2 => {
                assert_eq!(out.task.len(), 1);
                assert_eq!(out.task[0].header.step, 2);
                assert_eq!(truth.latent[0], -1.0);
            }
            _ => assert!(out.task.is_empty(), "tick {k}: {:?}", out.task),
        }
    }
}
