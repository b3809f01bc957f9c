//! "link" mode: the drone is the Tello emulator, flown over UDP by a real `tello_link`.

use std::time::{Duration, Instant};

use anyhow::Context;
use runtime::config::ClockConfig;
use runtime::{LoopStats, Shutdown};
use shared_types::ProcessState;
use sim::{EmulatorConfig, TelloEmulator};

use crate::camera_out::{frozen_at, CameraOut};
use crate::config::{LinkModeConfig, SimWorldConfig};
use crate::run::{Ports, Summary};

/// "link" mode: the drone is the Tello emulator, flown over UDP by `tello_link`; the camera
/// observes the emulator's world. The flight time counts from take-off.
#[allow(clippy::too_many_arguments)]
pub(crate) fn link(
    cfg: &SimWorldConfig,
    link_cfg: &LinkModeConfig,
    clock: &ClockConfig,
    seed: u64,
    ports: &mut Ports,
    camera: &mut CameraOut,
    stats: &mut LoopStats,
    shutdown: &Shutdown,
) -> anyhow::Result<Summary> {
    let mut ecfg = EmulatorConfig::new(link_cfg.listen);
    ecfg.state_to = link_cfg.state_to;
    ecfg.world = cfg.world.clone();
    ecfg.seed = seed;
    ecfg.faults = link_cfg.faults_at(0.0);
    ecfg.battery_start_pct = link_cfg.battery_pct;
    let mut emulator =
        TelloEmulator::bind(ecfg).context("sim_world.link: starting the emulated Tello")?;
    println!("tello emulator listening on {}", emulator.local_addr()?);
    let period_ns = clock.period_ns();
    let end_ns = (cfg.duration_s * 1e9) as u64;
    let mut summary = Summary::default();
    // Monotonic time minus world time, fixed for the flight (the world starts at take-off;
    // the run ends when the drone lands).
    let mut offset_ns: Option<u64> = None;
    let mut next_truth_ns = 0;
    let mut frames = Vec::new();
    let mut was_hovering = true;
    // `stand`: a copy of the world at its start, hovering, whose frames the camera shows
    // until a take-off.
    let mut stand = cfg
        .stand
        .then(|| (emulator.world().clone(), Instant::now()));
    let mut stand_out = Vec::new();
    while !shutdown.requested() {
        let started = Instant::now();
        frames.clear();
        let faults = link_cfg.faults_at(emulator.world().time_ns() as f64 * 1e-9);
        if faults != emulator.faults() {
            println!("sim_world link: faults now {faults:?}");
            emulator.set_faults(faults)?;
        }
        emulator.poll(|f, p| frames.push((*f, p.copied())));
        let world = emulator.world();
        let t = world.time_ns();
        if !emulator.flying() {
            if let Some((world, since)) = stand.as_mut().filter(|_| offset_ns.is_none()) {
                stand_frames(world, since, period_ns, &mut stand_out, camera, ports)?;
                std::thread::sleep(Duration::from_millis(2));
            }
            if offset_ns.is_some() {
                println!("sim_world link: the drone landed");
                // Keep answering a moment: the link may retry `land` if its reply was lost.
                let until = Instant::now() + Duration::from_millis(600);
                while Instant::now() < until && !shutdown.requested() {
                    emulator.poll(|_, _| {});
                }
                break;
            }
            continue;
        }
        stand = None;
        let offset = *offset_ns.get_or_insert_with(|| runtime::monotonic_ns().saturating_sub(t));
        for (f, payload) in &frames {
            let mut o = *f;
            o.header.stamp_ns = f.frame_stamp_ns + offset;
            o.header.step = o.header.stamp_ns / period_ns;
            o.frame_stamp_ns = o.header.stamp_ns;
            camera.set_frozen(frozen_at(&cfg.frozen_frames, f.frame_stamp_ns));
            camera.frame(&mut ports.observation, &o, payload.as_ref())?;
        }
        // The drone flies its sticks: centred is hovering (the link's failsafe, or a zero
        // command), recorded at the change as well as every period.
        let rc = emulator.rc();
        let hovering = rc[..3] == [0; 3];
        if t >= next_truth_ns || hovering != was_hovering {
            let mut m = world.ground_truth((t + offset) / period_ns);
            m.header.stamp_ns = t + offset;
            m.hovering = u8::from(hovering);
            ports.truth.send(m)?;
            if t >= next_truth_ns {
                next_truth_ns += period_ns;
                summary.ticks += 1;
            }
        }
        was_hovering = hovering;
        stats.record(started.elapsed());
        ports
            .health
            .maybe_report(stats, ProcessState::Running, (t + offset) / period_ns)?;
        if t >= end_ns {
            break;
        }
    }
    let e = emulator.stats();
    println!(
        "sim_world link: {} datagrams received, {} sent, {} dropped, {} duplicated, {} reordered, {} malformed, {} silenced, {} auto-landings, {} take-offs",
        e.received, e.sent, e.dropped, e.duplicated, e.reordered, e.malformed, e.silenced, e.auto_landings, e.takeoffs
    );
    Ok(summary)
}

/// A frame of the world and the payload's position in it, to render.
type WorldFrame = (
    shared_types::PayloadObservation,
    Option<nalgebra::Vector3<f64>>,
);

/// Advances the stand's world to now (hovering, no command) and renders its newest frame,
/// stamped on the monotonic clock (`frames`: reused).
fn stand_frames(
    world: &mut sim::SimWorld,
    since: &mut Instant,
    period_ns: u64,
    frames: &mut Vec<WorldFrame>,
    camera: &mut CameraOut,
    ports: &mut Ports,
) -> anyhow::Result<()> {
    let dt = since.elapsed().as_secs_f64();
    *since = Instant::now();
    frames.clear();
    world.advance_with(nalgebra::Vector3::zeros(), dt, |o, p| {
        frames.push((*o, p.copied()))
    });
    let offset = runtime::monotonic_ns().saturating_sub(world.time_ns());
    // The newest frame alone: a loop that fell behind (a loaded machine) skips frames, as a
    // camera does, rather than render a backlog that makes the next turn later still (and
    // the emulator's state packets with it).
    if let Some((f, payload)) = frames.last() {
        let mut o = *f;
        o.header.stamp_ns = f.frame_stamp_ns + offset;
        o.header.step = o.header.stamp_ns / period_ns;
        o.frame_stamp_ns = o.header.stamp_ns;
        camera.frame(&mut ports.observation, &o, payload.as_ref())?;
    }
    Ok(())
}
