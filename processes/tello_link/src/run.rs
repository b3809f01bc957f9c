//! The link's shell: the Tello client's sockets and the bus around [`LinkMachine`]. Commands
//! in (through the command watchdog), the machine's turns, its actions carried out: `rc` and
//! commands out, state packets out as telemetry, health.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use runtime::{CommandWatchdog, HealthReporter, LoopStats, ProcessContext, Publisher};
use shared_types::topics::{DRONE_TELEMETRY, VELOCITY_COMMAND};
use shared_types::{DroneTelemetry, FlightState, ProcessState, CONTROL_PERIOD_NS};
use tello_protocol::TelloClient;

use crate::config::LinkConfig;
use crate::link_machine::{Action, Input, LinkMachine, Start};
use crate::telemetry::from_state;

/// How often the loop looks at the sockets when no command wakes it.
const POLL: Duration = Duration::from_millis(5);

/// Carries out the machine's actions; the exit it asked for, if it did.
fn carry_out(
    client: &mut TelloClient,
    telemetry: Option<&mut Publisher<DroneTelemetry>>,
    actions: &mut Vec<Action>,
    now_ns: u64,
) -> anyhow::Result<Option<Result<(), String>>> {
    let mut telemetry = telemetry;
    let mut exit = None;
    for action in actions.drain(..) {
        match action {
            Action::Send { command, timeout } => {
                client.send_with_timeout(command, Instant::now(), timeout)?;
            }
            Action::Retry { command, timeout } => {
                // Past the quiet time abandon() ends now (a later instant than any taken
                // before it).
                client.abandon();
                client.send_with_timeout(command, Instant::now(), timeout)?;
            }
            Action::SendUnmatched(command) => client.send_unmatched(command)?,
            Action::Rc(rc) => client.send_rc(rc)?,
            Action::Abandon => client.abandon(),
            Action::Telemetry(s, link, flight) => {
                if let Some(p) = telemetry.as_deref_mut() {
                    let mut m = from_state(&s, link, flight);
                    m.state_packets = client.stats().state_packets as u32;
                    m.header.step = now_ns / CONTROL_PERIOD_NS;
                    m.header.stamp_ns = now_ns;
                    p.send(m)?;
                }
            }
            Action::Say(line) => println!("{line}"),
            Action::Exit(result) => exit = Some(result),
        }
    }
    Ok(exit)
}

/// Runs the link until shutdown (landing on the way out) or until its machine exits.
pub fn run(cfg: &LinkConfig, start: Start, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (bus, shutdown) = (&ctx.bus, &ctx.shutdown);
    let period_ns = ctx.clock.period_ns();
    let mut client = TelloClient::open(cfg.client()).context("opening the link")?;
    let mut machine = LinkMachine::new(cfg.clone(), start);
    let mut actions = Vec::new();
    // The first turn before the bus: a restarted link centres the drone's sticks first (the
    // bus takes a few hundred ms on a slow machine).
    let first = Input::Tick {
        velocity: None,
        ready: client.ready(Instant::now()),
    };
    machine.step(Instant::now(), first, &mut actions);
    carry_out(&mut client, None, &mut actions, runtime::monotonic_ns())?;
    let commands = bus.subscriber(VELOCITY_COMMAND, 16)?;
    let mut telemetry = bus.publisher(DRONE_TELEMETRY)?;
    // Every control period: the watchdog takes a link silent for two as hung (a stopped
    // link leaves the drone flying its last rc).
    let mut health = HealthReporter::with_period(bus, "tello_link", CONTROL_PERIOD_NS)?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Starting, 0)?;
    println!("state on {}", client.state_addr()?);
    let mut watchdog = CommandWatchdog::new(period_ns);
    let mut events = Vec::new();
    let mut stopping = false;
    // Commands of a source the mission does not let fly (`[tello_link] pilot`).
    let mut not_pilot = 0u64;
    let result = loop {
        commands.wait_wakeup(POLL)?;
        let started = Instant::now();
        let now_ns = runtime::monotonic_ns();
        commands.drain(|c| {
            if cfg.pilot.accepts(c.source()) {
                let _ = watchdog.offer(&c, now_ns);
            } else {
                if not_pilot == 0 {
                    tracing::warn!(
                        source = ?c.source(),
                        "a command not from the pilot ({:?}): not flown",
                        cfg.pilot
                    );
                }
                not_pilot += 1;
            }
        })?;
        let now = Instant::now();
        events.clear();
        client.poll(now, &mut events);
        for e in &events {
            machine.step(now, Input::Client(e), &mut actions);
        }
        if shutdown.requested() && !stopping {
            stopping = true;
            // Said first, so that the watchdog does not take the landing's wait for a hang.
            let _ = health.report(&mut stats, ProcessState::Stopping, 0);
            machine.step(now, Input::Shutdown, &mut actions);
        }
        // Only a flying drone has commands to follow (and deadlines to miss), and one that
        // waits for the pilot's first.
        let velocity = if machine.flight() == FlightState::Flying || machine.awaits_pilot() {
            watchdog.current(now_ns)
        } else {
            None
        };
        let ready = client.ready(now);
        machine.step(now, Input::Tick { velocity, ready }, &mut actions);
        if let Some(result) = carry_out(&mut client, Some(&mut telemetry), &mut actions, now_ns)? {
            break result;
        }
        stats.record(started.elapsed());
        stats.missed_deadlines = watchdog.expiries;
        let state = if stopping {
            ProcessState::Stopping
        } else {
            machine.health()
        };
        health.maybe_report(&mut stats, state, now_ns / period_ns)?;
    };
    let _ = health.report(&mut stats, ProcessState::Stopping, 0);
    print_counters(&client, &watchdog, &machine);
    if not_pilot > 0 {
        println!(
            "tello_link: {not_pilot} commands not flown: their source is not the pilot ({:?})",
            cfg.pilot
        );
    }
    runtime::linger();
    match result {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) => bail!(e),
    }
}

fn print_counters(client: &TelloClient, watchdog: &CommandWatchdog, machine: &LinkMachine) {
    let s = client.stats();
    let counters = machine.counters();
    println!(
        "tello_link: {} commands, {} answered, {} timeouts, {} unsolicited replies, {} misfits, \
         {} rc sent, {} state packets, {} bad state packets, {} foreign datagrams, \
         {} rejected velocity commands ({} old ticks, {} future ticks, {} late, {} not finite), \
         {} hovers, landed: {}",
        s.commands,
        s.answered,
        s.timeouts,
        s.unsolicited,
        s.misfits,
        s.rc_sent,
        s.state_packets,
        s.bad_state,
        s.foreign,
        watchdog.rejected(),
        watchdog.old_ticks,
        watchdog.future_ticks,
        watchdog.late,
        watchdog.not_finite,
        counters.hovers,
        counters.landed.unwrap_or("no")
    );
}
