//! The tunnel's loop: one thread, woken by the other side's data (the carrier is reactive),
//! by what this host sends (a listener on each outgoing topic) and by the clock handshake;
//! every wake moves what is pending both ways at once, so no message waits for a poll.
//! Discovery (services appearing and going on either side) and probes run on an interval.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use runtime::event_loop::SHUTDOWN_POLL;
use runtime::{host_monotonic_ns, BusConfig, HealthReporter, LoopStats, ProcessContext};
use shared_types::ProcessState;

use crate::clock_role::ClockRole;
use crate::config::{Crossing, TunnelConfig};
use crate::peer::{Peer, PeerChange, PeerWatch};

/// The link over Zenoh.
pub type ZenohLink = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// After this long without the other side the tunnel says so, once, with what to check.
const MISSING_AFTER: Duration = Duration::from_secs(5);

/// Opens the link: its node, the Zenoh session, the allow-list.
pub fn open_link(
    cfg: &TunnelConfig,
    zenoh: zenoh::Config,
    bus: &BusConfig,
    crossing: Crossing,
) -> anyhow::Result<ZenohLink> {
    let config = runtime::link::link_config(bus)?;
    let node = runtime::link::link_node(&config, "tunnel.link")?;
    let carrier = ZenohCarrier::create(zenoh).map_err(|e| {
        anyhow!(
            "opening the Zenoh session (listen {:?}, connect {:?}): {e:?}; is the address \
             this host's, and the port free?",
            cfg.listen,
            cfg.connect
        )
    })?;
    Ok(Link::new(node, Tunnel::new(carrier, &config))
        .with_filter(move |name| crossing.admits(name.as_str())))
}

fn say(change: PeerChange, cfg: &TunnelConfig) {
    match change {
        PeerChange::Arrived => tracing::info!("the other side is here"),
        PeerChange::Left => tracing::warn!(
            silent_s = cfg.peer_silent_s,
            "the other side went silent: nothing crosses until it is back"
        ),
        PeerChange::Missing { waited_ns } => tracing::warn!(
            "no word from the other side after {:.0} s (listen {:?}, connect {:?}): is its \
             tunnel running, on the same port, and is the address right?",
            waited_ns as f64 * 1e-9,
            cfg.listen,
            cfg.connect
        ),
    }
}

/// Runs until shutdown.
pub fn run(
    cfg: &TunnelConfig,
    ctx: &ProcessContext,
    mut link: ZenohLink,
    crossing: &Crossing,
    follows: bool,
) -> anyhow::Result<ExitCode> {
    let wake = link
        .listener()
        .map_err(|e| anyhow!("the tunnel's wake listener: {e:?}"))?;
    let outgoing = crossing
        .send
        .iter()
        .map(|t| ctx.bus.topic_listener(t))
        .collect::<Result<Vec<_>, _>>()?;
    let (mut clock, inbound) = ClockRole::open(&ctx.bus, follows, secs_ns(cfg.probe_period_s))?;
    let mut health = HealthReporter::new(&ctx.bus, "tunnel")?;
    let mut stats = LoopStats::default();
    let mut peer = PeerWatch::new(
        host_monotonic_ns(),
        secs_ns(cfg.peer_silent_s),
        MISSING_AFTER.as_nanos() as u64,
    );
    tracing::info!(
        send = ?crossing.send.iter().map(|t| t.short_name()).collect::<Vec<_>>(),
        receive = ?crossing.receive.iter().map(|t| t.short_name()).collect::<Vec<_>>(),
        clock = if follows { "follows the other side's" } else { "leads" },
        "tunnel up; waiting for the other side"
    );

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .context("creating the tunnel's wait set")?;
    let _wake_guard = waitset
        .attach_notification(&wake)
        .context("attaching the tunnel's wake")?;
    let _clock_guard = waitset
        .attach_notification(inbound.listener())
        .context("attaching the clock handshake")?;
    let _out_guards = outgoing
        .iter()
        .map(|l| waitset.attach_notification(l))
        .collect::<Result<Vec<_>, _>>()
        .context("attaching an outgoing topic")?;
    let interval = waitset
        .attach_interval(Duration::from_secs_f64(cfg.discovery_period_s))
        .context("attaching the discovery interval")?;

    while !ctx.shutdown.requested() {
        let mut ticked = false;
        waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    ticked |= id.has_event_from(&interval);
                    CallbackProgression::Continue
                },
                SHUTDOWN_POLL,
            )
            .context("waiting on the tunnel's wait set")?;
        let started = Instant::now();
        let _ = wake.try_wait(|_| {});
        for l in &outgoing {
            let _ = l.try_wait(|_| {});
        }
        // In first (a probe, a reply), then the handshake's answer out with the rest.
        propagate(&mut link);
        let heard = clock.receive(&inbound)?;
        let now = host_monotonic_ns();
        if heard.messages > 0 {
            if let Some(change) = peer.heard(now) {
                say(change, cfg);
            }
        }
        if ticked {
            if let Err(e) = link.discover() {
                tracing::warn!("discovery: {e}");
            }
            clock.tick()?;
            if let Some(change) = peer.poll(now) {
                say(change, cfg);
            }
        }
        propagate(&mut link);
        stats.record(started.elapsed());
        let state = if peer.state() == Peer::Present {
            ProcessState::Running
        } else {
            ProcessState::Degraded
        };
        health.maybe_report(&mut stats, state, 0)?;
    }
    health.report(&mut stats, ProcessState::Stopping, 0)?;
    if let Some(o) = clock.estimate() {
        tracing::info!(
            offset_s = o.offset_ns as f64 * 1e-9,
            rtt_ms = o.rtt_ns as f64 * 1e-6,
            exchanges = o.exchanges,
            "the other side's clock, last estimate"
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn propagate(link: &mut ZenohLink) {
    if let Err(e) = link.propagate() {
        tracing::warn!("moving samples: {e}");
    }
}

fn secs_ns(s: f64) -> u64 {
    (s * 1e9) as u64
}
