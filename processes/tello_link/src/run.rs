//! The link's loop: commands in, `rc` out, state in, telemetry out, failsafes.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use runtime::{CommandWatchdog, HealthReporter, LoopStats, ProcessContext};
use shared_types::topics::{DRONE_TELEMETRY, VELOCITY_COMMAND};
use shared_types::{FlightState, LinkState, ProcessState, CONTROL_PERIOD_NS};
use tello_protocol::{Command, Event, Query, Reply, TelloClient, TelloState};

use crate::config::LinkConfig;
use crate::telemetry::from_state;

/// No state packet for this long: the link is lost.
const STATE_SILENCE: Duration = Duration::from_secs(1);
/// How often the loop looks at the sockets when no command wakes it.
const POLL: Duration = Duration::from_millis(5);

const HOVER: Command = Command::Rc {
    right: 0,
    forward: 0,
    up: 0,
    yaw: 0,
};

/// What the link did, printed at the end.
#[derive(Debug, Default)]
struct Counters {
    /// Times the command stream stopped and the drone was made to hover.
    hovers: u64,
    /// Why the drone landed, if it did.
    landed: Option<&'static str>,
}

/// Waits up to `wait` for a state packet.
fn first_state(
    client: &mut TelloClient,
    events: &mut Vec<Event>,
    wait: Duration,
    stop: impl Fn() -> bool,
) -> Option<TelloState> {
    let until = Instant::now() + wait;
    while Instant::now() < until && !stop() {
        events.clear();
        client.poll(Instant::now(), events);
        if let Some(s) = events.iter().find_map(|e| match e {
            Event::State(s) => Some(*s),
            _ => None,
        }) {
            return Some(s);
        }
        std::thread::sleep(POLL);
    }
    None
}

/// Height above the take-off point at which the state stream says the drone is airborne.
const AIRBORNE_CM: i32 = 20;

enum TakeOff {
    Airborne,
    Interrupted,
}

/// Sends `takeoff` and waits for its `ok` — or for the state stream to show the drone
/// airborne, when the reply was lost. Re-sent (twice at most) only while the state says it is
/// still on the ground, so a lost reply never makes it take off twice.
fn take_off(
    client: &mut TelloClient,
    cfg: &LinkConfig,
    events: &mut Vec<Event>,
    stop: impl Fn() -> bool,
) -> anyhow::Result<TakeOff> {
    let timeout = Duration::from_secs_f64(cfg.takeoff_timeout_s);
    let mut height_cm = 0;
    for _ in 0..3 {
        while !client.ready(Instant::now()) {
            client.poll(Instant::now(), events);
            std::thread::sleep(POLL);
        }
        client.send_with_timeout(Command::Takeoff, Instant::now(), timeout)?;
        loop {
            if stop() {
                return Ok(TakeOff::Interrupted);
            }
            std::thread::sleep(POLL);
            events.clear();
            client.poll(Instant::now(), events);
            let mut timed_out = false;
            for e in events.iter() {
                match e {
                    Event::Answered {
                        reply: Reply::Ok, ..
                    } => return Ok(TakeOff::Airborne),
                    Event::Answered { reply, .. } => bail!("take-off refused: {reply}"),
                    Event::TimedOut { .. } => timed_out = true,
                    Event::State(s) => height_cm = s.height_cm,
                }
            }
            if height_cm >= AIRBORNE_CM {
                tracing::warn!(
                    "no reply to `takeoff`, but the drone reports {height_cm} cm: airborne"
                );
                return Ok(TakeOff::Airborne);
            }
            if timed_out {
                break;
            }
        }
    }
    bail!(
        "no answer to `takeoff` (3 tries of {} s) and the drone reports {height_cm} cm",
        cfg.takeoff_timeout_s
    )
}

/// Sends hover, then `land` three times at once (a lost datagram cannot keep the drone up;
/// a second `land` is harmless), then waits up to 0.75 s for an answer (3 × 0.25 s, re-sent
/// each time). Any command in flight is abandoned, so the link exits within 2 s of a
/// shutdown request even over a lossy link.
fn land(client: &mut TelloClient, events: &mut Vec<Event>) -> anyhow::Result<()> {
    client.send_rc(HOVER)?;
    client.abandon();
    for _ in 0..3 {
        client.send_unmatched(Command::Land)?;
    }
    let answer = client.request(Command::Land, 3, Duration::from_millis(250), events, || {
        false
    })?;
    if answer.is_none() {
        tracing::error!("no answer to `land`: the drone may still be flying");
    }
    Ok(())
}

/// How the link starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// As the mission says: take off (`takeoff`), or take over a drone already airborne.
    Mission,
    /// After a crash of the link: take over an airborne drone, never take off.
    TakeOver,
}

/// Runs the link until shutdown; lands on the way out.
pub fn run(cfg: &LinkConfig, start: Start, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (clock, bus, shutdown) = (&ctx.clock, &ctx.bus, &ctx.shutdown);
    let period_ns = (clock.period_s * 1e9) as u64;
    let mut client = TelloClient::open(cfg.client()).context("opening the link")?;
    if start == Start::TakeOver {
        // Restarted after a crash: the drone still flies the dead link's last sticks. Centre
        // them before anything else (the bus, the handshake: a few hundred ms on a slow
        // machine); the drone is still in SDK mode, and on the ground rc does nothing.
        client.send_rc(HOVER)?;
    }
    let commands = bus.subscriber(VELOCITY_COMMAND, 16)?;
    let mut telemetry = bus.publisher(DRONE_TELEMETRY)?;
    // Every control period: the watchdog takes a link silent for two as hung (a stopped
    // link leaves the drone flying its last rc).
    let mut health = HealthReporter::with_period(bus, "tello_link", CONTROL_PERIOD_NS)?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Starting, 0)?;
    println!("state on {}", client.state_addr()?);
    let timeout = Duration::from_secs_f64(cfg.reply_timeout_s);
    let mut events = Vec::new();

    // Handshake, battery, take-off: blocking, nothing else to do yet.
    let stop = || shutdown.requested();
    let hello = client.request(
        Command::Sdk,
        cfg.handshake_attempts,
        timeout,
        &mut events,
        stop,
    )?;
    match hello {
        _ if shutdown.requested() => return Ok(ExitCode::SUCCESS),
        Some(Reply::Ok) => {}
        Some(r) => bail!("the drone at {} answered `command` with {r:?}", cfg.drone),
        None => bail!(
            "no answer to `command` from {} after {} attempts of {} s",
            cfg.drone,
            cfg.handshake_attempts,
            cfg.reply_timeout_s
        ),
    }
    // The battery from the state stream (10 Hz once in SDK mode), else by asking.
    let first = first_state(&mut client, &mut events, Duration::from_secs(2), stop);
    let battery = match first {
        Some(state) => Some(f64::from(state.battery_pct)),
        None => client
            .request(
                Command::Read(Query::Battery),
                cfg.handshake_attempts,
                timeout,
                &mut events,
                stop,
            )?
            .and_then(|r| r.number()),
    };
    if shutdown.requested() {
        return Ok(ExitCode::SUCCESS);
    }
    let mut flight = FlightState::Landed;
    // A link restarted mid-flight (it crashed, or was killed) finds the drone up: it takes
    // over where it is. A second `takeoff` would be refused, and hovering is the safe state.
    let airborne = first.is_some_and(|s| s.height_cm >= AIRBORNE_CM);
    if airborne {
        tracing::warn!(
            ?battery,
            "the drone is airborne already (a restarted link): taking over, no take-off"
        );
        println!("tello_link: drone airborne at start, taking over");
        client.send_rc(HOVER)?;
        flight = FlightState::Flying;
    } else if start == Start::TakeOver {
        // A supervisor's restart never takes off. A drone whose state says it is down is
        // left alone; one that says nothing may be up and deaf to nothing but state, so it
        // is told to land (harmless on the ground).
        if first.is_some() {
            println!("tello_link: the drone is not airborne: nothing to take over");
        } else {
            tracing::warn!("no state from the drone: landing it, in case it is airborne");
            println!("tello_link: no state from the drone: sent land");
            land(&mut client, &mut events)?;
        }
        let _ = health.report(&mut stats, ProcessState::Stopping, 0);
        runtime::linger();
        return Ok(ExitCode::SUCCESS);
    } else if cfg.takeoff {
        match battery {
            Some(b) if b < cfg.min_battery_pct => bail!(
                "battery at {b}% is below tello_link.min_battery_pct = {}%: refusing to take off",
                cfg.min_battery_pct
            ),
            Some(_) => {}
            None => bail!("the drone did not report its battery: refusing to take off"),
        }
        match take_off(&mut client, cfg, &mut events, stop)? {
            TakeOff::Airborne => flight = FlightState::Flying,
            TakeOff::Interrupted => {
                // Interrupted during take-off: it may be airborne, so land.
                land(&mut client, &mut events)?;
                return Ok(ExitCode::SUCCESS);
            }
        }
    }
    tracing::info!(drone = %cfg.drone, ?battery, "link up");

    let mut watchdog = CommandWatchdog::new(period_ns);
    let mut counters = Counters::default();
    let land_after = Duration::from_secs_f64(cfg.land_after_s);
    let rc_period = Duration::from_secs_f64(cfg.rc_period_s);
    let status_period = Duration::from_secs_f64(cfg.status_period_s);
    let mut last_active = Instant::now();
    let mut last_rc: Option<Command> = None;
    let mut next_rc = Instant::now();
    let mut next_status = Instant::now() + status_period;
    let mut last_state = Instant::now();
    let mut link = LinkState::Connected;
    let mut hovering = true;
    while !shutdown.requested() {
        commands.wait_wakeup(POLL)?;
        let started = Instant::now();
        let now_ns = runtime::monotonic_ns();
        commands.drain(|c| {
            let _ = watchdog.offer(&c, now_ns);
        })?;
        let now = Instant::now();
        events.clear();
        client.poll(now, &mut events);
        for e in &events {
            match e {
                Event::State(s) => {
                    last_state = now;
                    link = LinkState::Connected;
                    let mut m = from_state(s, link, flight);
                    m.state_packets = client.stats().state_packets as u32;
                    m.header.step = now_ns / period_ns;
                    m.header.stamp_ns = now_ns;
                    telemetry.send(m)?;
                }
                Event::Answered {
                    command: Command::Land,
                    reply: Reply::Ok,
                } => flight = FlightState::Landed,
                Event::Answered { .. } | Event::TimedOut { .. } => {}
            }
        }
        if now.duration_since(last_state) > STATE_SILENCE && link != LinkState::Lost {
            link = LinkState::Lost;
            tracing::warn!("no state packet for {STATE_SILENCE:?}");
        }
        if flight == FlightState::Flying {
            let velocity = watchdog.current(now_ns);
            if velocity.is_some() {
                last_active = now;
                hovering = false;
            } else if !hovering {
                hovering = true;
                counters.hovers += 1;
                tracing::warn!("command deadline passed: hover");
            }
            let rc = velocity.map_or(HOVER, |v| {
                let s = cfg.rc_scale;
                Command::rc_from_normalised(v[0] * s[0], v[1] * s[1], v[2] * s[2], 0.0)
            });
            if now.duration_since(last_active) > land_after {
                tracing::warn!("no command for {} s: landing", cfg.land_after_s);
                client.send_rc(HOVER)?;
                flight = FlightState::Landing;
                counters.landed = Some("command silence");
            } else if last_rc != Some(rc) || now >= next_rc {
                client.send_rc(rc)?;
                last_rc = Some(rc);
                next_rc = now + rc_period;
            }
        }
        if flight == FlightState::Landing && client.ready(now) {
            client.send(Command::Land, now)?;
        }
        if flight == FlightState::Flying && client.ready(now) && now >= next_status {
            client.send(Command::Read(Query::Battery), now)?;
            next_status = now + status_period;
        }
        stats.record(started.elapsed());
        stats.missed_deadlines = watchdog.expiries;
        let state = match (flight, link) {
            (_, LinkState::Lost) | (FlightState::Landing | FlightState::Landed, _) => {
                ProcessState::Degraded
            }
            _ if counters.hovers > 0 => ProcessState::Degraded,
            _ => ProcessState::Running,
        };
        health.maybe_report(&mut stats, state, now_ns / period_ns)?;
    }

    // Shutdown: stop, then land (retried: a lost `land` must not leave the drone up). Said
    // first, so that the watchdog does not take the landing's wait for a hang.
    let _ = health.report(&mut stats, ProcessState::Stopping, 0);
    if matches!(flight, FlightState::Flying | FlightState::Landing) {
        land(&mut client, &mut events)?;
        counters.landed.get_or_insert("shutdown");
    }
    let _ = health.report(&mut stats, ProcessState::Stopping, 0);
    let s = client.stats();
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
    runtime::linger();
    Ok(ExitCode::SUCCESS)
}
