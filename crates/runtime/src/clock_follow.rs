//! Following the run's clock from another host: a thread with a node of its own
//! (`<process>.clock`) hears the tunnel's [`ClockOffset`] on this host's bus and sets it as
//! the process's clock offset ([`crate::clock::follow`]), for as long as the process runs.
//!
//! A process that follows must not act on its own clock first, so [`start_following`]
//! returns only once the first offset is set, or fails saying that the tunnel has not
//! measured one (the other host is not reachable, or its tunnel is not up).

use std::time::Duration;

use crossbeam_channel::{bounded, Receiver, Sender};
use shared_types::topics::CLOCK_OFFSET;
use shared_types::ClockOffset;

use crate::bus::{Bus, BusConfig};
use crate::error::BusError;
use crate::side_thread::SideSlot;

/// The following node's name: the process's, and this.
pub const NODE_SUFFIX: &str = ".clock";

/// Following could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FollowError {
    /// The thread's node or subscriber could not be opened.
    #[error("following the run's clock: {0}")]
    Bus(#[from] BusError),
    /// No offset came in time.
    #[error(
        "no clock from the leading host after {waited_s:.0} s: this host follows the run's \
         clock ([clock] reference = \"tunnel\"), which its tunnel measures against the other \
         host's; is the tunnel running here, and connected to the other side?"
    )]
    NoOffset {
        /// How long it waited.
        waited_s: f64,
    },
    /// The thread could not be spawned.
    #[error("starting the clock thread: {0}")]
    Thread(#[from] std::io::Error),
}

/// The thread that follows the offset.
static FOLLOWER: SideSlot = SideSlot::new();

fn apply(o: &ClockOffset) {
    crate::clock::follow(o.offset_ns, o.wall_offset_ns);
}

/// Starts following the clock offset published on `cfg`'s bus, waiting up to `timeout` for
/// the first (`None`: not at all; the logger, which starts before the tunnel, follows once
/// it comes). A second call does nothing.
pub fn start_following(
    cfg: &BusConfig,
    process: &str,
    timeout: Option<Duration>,
) -> Result<(), FollowError> {
    let Some(slot) = FOLLOWER.vacant() else {
        return Ok(());
    };
    let (started, first) = bounded(1);
    let (cfg, node) = (cfg.clone(), format!("{process}{NODE_SUFFIX}"));
    slot.spawn("clock-follow", move |stopped| {
        follow_loop(&cfg, &node, timeout, &started, &stopped);
    })?;
    let Some(limit) = timeout else {
        return Ok(());
    };
    let outcome = first.recv().unwrap_or(Err(FollowError::NoOffset {
        waited_s: limit.as_secs_f64(),
    }));
    if outcome.is_err() {
        // Its thread has ended: let its node close.
        FOLLOWER.stop();
    }
    outcome
}

fn follow_loop(
    cfg: &BusConfig,
    node: &str,
    timeout: Option<Duration>,
    started: &Sender<Result<(), FollowError>>,
    stopped: &Receiver<()>,
) {
    let opened = Bus::open(cfg, node).and_then(|bus| {
        let sub = bus.subscriber(CLOCK_OFFSET, 4)?;
        Ok((bus, sub))
    });
    let (_bus, sub) = match opened {
        Ok(o) => o,
        Err(e) => {
            let _ = started.send(Err(e.into()));
            return;
        }
    };
    let begun = std::time::Instant::now();
    let mut first = true;
    loop {
        if stopped.try_recv().is_ok() {
            return;
        }
        let _ = sub.wait_wakeup(crate::event_loop::SHUTDOWN_POLL);
        if let Ok(Some(o)) = sub.latest() {
            apply(&o);
            if first {
                first = false;
                tracing::info!(
                    offset_s = o.offset_ns as f64 * 1e-9,
                    rtt_ms = o.rtt_ns as f64 * 1e-6,
                    "following the run's clock"
                );
                let _ = started.send(Ok(()));
            }
        }
        if let Some(limit) = timeout.filter(|&t| first && begun.elapsed() >= t) {
            let waited_s = limit.as_secs_f64();
            let _ = started.send(Err(FollowError::NoOffset { waited_s }));
            return;
        }
    }
}

/// Stops following (the offset last set stays); joins the thread, whose node closes. Called
/// by [`crate::process_main`] as the process ends.
pub fn stop_following() {
    FOLLOWER.stop();
}
