//! The tunnel's side of the clock handshake: the leading host answers probes; the following
//! host probes, estimates, publishes the offset on its bus for its processes and follows it
//! itself. Either way each exchange also tells that the other side is there.

use runtime::{host_monotonic_ns, Bus, BusError, Publisher, Subscriber};
use shared_types::topics::{CLOCK_OFFSET, CLOCK_PROBE, CLOCK_REPLY};
use shared_types::{ClockOffset, ClockProbe, ClockReply};

use crate::clock_sync::{exchange, host_wall_minus_mono_ns, reply, OffsetEstimator};

/// What the handshake did on a wake.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Heard {
    /// Messages from the other side.
    pub messages: u64,
}

/// What the other side sends: probes to a leader, replies to a follower. Apart from the
/// role, so that its listener stays attached to the wait set while the role works.
pub enum Inbound {
    /// A leader's.
    Probes(Subscriber<ClockProbe>),
    /// A follower's.
    Replies(Subscriber<ClockReply>),
}

impl Inbound {
    /// The listener to attach.
    pub fn listener(&self) -> &runtime::event_loop::Listener {
        match self {
            Self::Probes(s) => s.listener(),
            Self::Replies(s) => s.listener(),
        }
    }
}

/// The leader's ports.
pub struct Leader {
    replies: Publisher<ClockReply>,
}

/// The follower's ports and estimate.
pub struct Follower {
    id: u64,
    probes: Publisher<ClockProbe>,
    offsets: Publisher<ClockOffset>,
    estimator: OffsetEstimator,
    period_ns: u64,
    next_probe_ns: u64,
}

/// This host's role (each boxed: ports are large).
pub enum ClockRole {
    /// This host's clock is the run's.
    Leader(Box<Leader>),
    /// This host runs on the other's.
    Follower(Box<Follower>),
}

impl ClockRole {
    /// The ports of the role on `bus`; a follower probes every `probe_period_ns`.
    pub fn open(
        bus: &Bus,
        follows: bool,
        probe_period_ns: u64,
    ) -> Result<(Self, Inbound), BusError> {
        if !follows {
            let leader = Leader {
                replies: bus.publisher(CLOCK_REPLY)?,
            };
            return Ok((
                Self::Leader(Box::new(leader)),
                Inbound::Probes(bus.subscriber(CLOCK_PROBE, 16)?),
            ));
        }
        let follower = Follower {
            // Tells this host's replies from any other follower's.
            id: u64::from(std::process::id()) << 32 ^ host_monotonic_ns(),
            probes: bus.publisher(CLOCK_PROBE)?,
            offsets: bus.publisher(CLOCK_OFFSET)?,
            estimator: OffsetEstimator::default(),
            period_ns: probe_period_ns.max(1),
            next_probe_ns: 0,
        };
        Ok((
            Self::Follower(Box::new(follower)),
            Inbound::Replies(bus.subscriber(CLOCK_REPLY, 16)?),
        ))
    }

    /// Handles what arrived on `inbound`: replies to probes (leader), estimates (follower).
    pub fn receive(&mut self, inbound: &Inbound) -> anyhow::Result<Heard> {
        let mut heard = Heard::default();
        match (self, inbound) {
            (Self::Leader(l), Inbound::Probes(probes)) => {
                probes.consume_wakeups()?;
                while let Some(p) = probes.receive()? {
                    let t2 = host_monotonic_ns();
                    let r = reply(&p, t2, host_monotonic_ns(), host_wall_minus_mono_ns());
                    l.replies.send(r)?;
                    heard.messages += 1;
                }
            }
            (Self::Follower(f), Inbound::Replies(replies)) => {
                replies.consume_wakeups()?;
                while let Some(r) = replies.receive()? {
                    let t4 = host_monotonic_ns();
                    if r.follower != f.id {
                        continue;
                    }
                    let estimate = f.estimator.add(exchange(&r, t4, host_wall_minus_mono_ns()));
                    // The tunnel runs on the run's clock too (its Health, its stamps).
                    runtime::clock::follow(estimate.offset_ns, estimate.wall_offset_ns);
                    let mut o = estimate;
                    o.header.stamp_ns = runtime::monotonic_ns();
                    f.offsets.send(o)?;
                    heard.messages += 1;
                }
            }
            // ClockRole::open pairs each role with its own inbound; any other pair hears nothing.
            _ => anyhow::bail!("the clock handshake's role and its inbound topic differ"),
        }
        Ok(heard)
    }

    /// Time passed: a follower probes when one is due.
    pub fn tick(&mut self) -> anyhow::Result<()> {
        if let Self::Follower(f) = self {
            let now = host_monotonic_ns();
            if now >= f.next_probe_ns {
                f.next_probe_ns = now + f.period_ns;
                let mut p = ClockProbe {
                    follower: f.id,
                    origin_ns: host_monotonic_ns(),
                    ..Default::default()
                };
                p.header.stamp_ns = p.origin_ns;
                f.probes.send(p)?;
            }
        }
        Ok(())
    }

    /// The follower's estimate so far.
    pub fn estimate(&self) -> Option<ClockOffset> {
        match self {
            Self::Leader(_) => None,
            Self::Follower(f) => f.estimator.estimate(),
        }
    }
}
