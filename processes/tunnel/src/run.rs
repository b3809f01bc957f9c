//! The tunnel's loop: one thread, woken by the other side's data (the carrier is reactive),
//! by what this host sends (a listener on each outgoing topic) and by the clock handshake;
//! every wake moves what is pending both ways at once, so no message waits for a poll.
//! Probes run on an interval; discovery (services appearing and going on either side) runs
//! when something changed ([`crate::discovery`]).

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use runtime::event_loop::SHUTDOWN_POLL;
use runtime::{host_monotonic_ns, Bus, HealthReporter, LoopStats, ProcessContext};
use shared_types::ProcessState;

use crate::arrivals::Arrivals;
use crate::clock_role::{ClockRole, Inbound};
use crate::config::{Crossing, TunnelConfig};
use crate::discovery::Discovery;
use crate::local_services::LocalServices;
use crate::peer::{Peer, PeerChange, PeerWatch};
use crate::shared_carrier::{OfferWatch, SharedCarrier};

/// The link over Zenoh.
pub type ZenohLink = Link<ipc::Service, Tunnel<SharedCarrier>>;

/// After this long without the other side the tunnel says so, once, with what to check.
const MISSING_AFTER: Duration = Duration::from_secs(5);

/// Opens the link: its node, the Zenoh session, the allow-list; and a watch on the other
/// side's offers.
pub fn open_link(
    cfg: &TunnelConfig,
    zenoh: zenoh::Config,
    bus: &Bus,
    crossing: Crossing,
) -> anyhow::Result<(ZenohLink, OfferWatch)> {
    let config = bus.link_config();
    let node = runtime::link::link_node(&config, "tunnel.link")?;
    let carrier = ZenohCarrier::create(zenoh).map_err(|e| {
        anyhow!(
            "opening the Zenoh session (listen {:?}, connect {:?}): {e:?}; is the address \
             this host's, and the port free?",
            cfg.listen,
            cfg.connect
        )
    })?;
    let carrier = SharedCarrier::new(carrier);
    let offers = carrier.watch();
    let link = Link::new(node, Tunnel::new(carrier, &config))
        .with_filter(move |name| crossing.admits(name.as_str()));
    Ok((link, offers))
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

/// What the loop turns: the link and the state around it.
struct Turns<'a> {
    cfg: &'a TunnelConfig,
    link: ZenohLink,
    clock: ClockRole,
    peer: PeerWatch,
    offers: OfferWatch,
    locals: LocalServices,
    arrivals: Arrivals,
    discovery: Discovery,
    health: HealthReporter,
    stats: LoopStats,
}

impl Turns<'_> {
    /// One wake: what is pending moves both ways, the handshake answers, on a tick the
    /// probes run, and a look for services runs when something changed.
    fn turn(&mut self, inbound: &Inbound, ticked: bool) -> anyhow::Result<()> {
        let started = Instant::now();
        // In first (a probe, a reply), then the handshake's answer out with the rest.
        propagate(&mut self.link);
        let heard = self.clock.receive(inbound)?;
        let now = host_monotonic_ns();
        if heard.messages > 0 {
            if let Some(change) = self.peer.heard(now) {
                self.changed(change, now);
            }
        }
        if ticked {
            self.clock.tick()?;
            if let Some(change) = self.peer.poll(now) {
                self.changed(change, now);
            }
        }
        propagate(&mut self.link);
        self.arrivals.wake()?;
        // Timed apart from discovery: the loop's time is what a sample waits.
        self.stats.record(started.elapsed());
        if self.offers.moved() || (ticked && self.locals.appeared()) {
            self.discovery.changed(now);
        }
        if self.discovery.due(now) {
            let t = Instant::now();
            if let Err(e) = self.link.discover() {
                tracing::warn!("discovery: {e}");
            }
            self.discovery.ran(now, t.elapsed().as_nanos() as u64);
        }
        let state = if self.peer.state() == Peer::Present {
            ProcessState::Running
        } else {
            ProcessState::Degraded
        };
        self.health.maybe_report(&mut self.stats, state, 0)?;
        Ok(())
    }

    fn changed(&mut self, change: PeerChange, now: u64) {
        say(change, self.cfg);
        if change == PeerChange::Arrived {
            // Its services may be new (a restarted side): look for them now.
            self.discovery.changed(now);
        }
    }

    fn finish(&mut self) -> anyhow::Result<()> {
        self.health
            .report(&mut self.stats, ProcessState::Stopping, 0)?;
        if let Some(o) = self.clock.estimate() {
            tracing::info!(
                offset_s = o.offset_ns as f64 * 1e-9,
                rtt_ms = o.rtt_ns as f64 * 1e-6,
                exchanges = o.exchanges,
                "the other side's clock, last estimate"
            );
        }
        tracing::info!(
            notified = self.arrivals.notified,
            "woke this host's subscribers after their samples came"
        );
        tracing::info!(
            looks = self.discovery.runs,
            longest_ms = self.discovery.max_ns as f64 * 1e-6,
            mean_ms = self.discovery.total_ns as f64 * 1e-6 / self.discovery.runs.max(1) as f64,
            "discovery"
        );
        Ok(())
    }
}

/// Runs until shutdown.
pub fn run(
    cfg: &TunnelConfig,
    ctx: &ProcessContext,
    (mut link, offers): (ZenohLink, OfferWatch),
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
    let (clock, inbound) = ClockRole::open(&ctx.bus, follows, secs_ns(cfg.probe_period_s))?;
    // The clock's replies and probes are read here after each turn: no one else waits on them.
    let received: Vec<_> = crossing
        .receive
        .iter()
        .copied()
        .filter(|t| !crate::config::is_clock_topic(t))
        .collect();
    let arrivals = Arrivals::open(&ctx.bus, link.node(), &received)?;
    let locals = LocalServices::new(
        link.node().config(),
        crossing.send.iter().chain(&crossing.receive),
    )?;
    let now = host_monotonic_ns();
    let mut turns = Turns {
        cfg,
        link,
        clock,
        peer: PeerWatch::new(
            now,
            secs_ns(cfg.peer_silent_s),
            MISSING_AFTER.as_nanos() as u64,
        ),
        offers,
        arrivals,
        locals,
        discovery: Discovery::new(
            now,
            secs_ns(cfg.recheck_s),
            secs_ns(cfg.full_discovery_period_s),
        ),
        health: HealthReporter::new(&ctx.bus, "tunnel")?,
        stats: LoopStats::default(),
    };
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
    let tick = Duration::from_secs_f64(cfg.check_period_s.min(cfg.probe_period_s));
    let interval = waitset
        .attach_interval(tick)
        .context("attaching the tunnel's interval")?;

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
        let _ = wake.try_wait(|_| {});
        for l in &outgoing {
            let _ = l.try_wait(|_| {});
        }
        turns.turn(&inbound, ticked)?;
    }
    turns.finish()?;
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
