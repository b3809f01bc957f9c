//! Lockstep: advance when the awaited message for tick k arrives, not on the wall clock.

use std::time::{Duration, Instant};

use shared_types::WireMessage;

use crate::error::ReceiveError;
use crate::event_loop::SHUTDOWN_POLL;
use crate::shutdown::Shutdown;
use crate::subscriber::Subscriber;

/// The outcome of waiting for tick k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Awaited<T> {
    /// The message for tick k.
    Arrived(T),
    /// It did not come within the timeout (a missed deadline).
    TimedOut,
    /// Shutdown was requested while waiting.
    Shutdown,
}

/// Waits up to `timeout` for the message of `step` on `subscriber`.
///
/// Messages of earlier ticks (late answers) are discarded and counted in `stale`; a message
/// of a later tick also ends the wait (returned as arrived), so the caller can see that it is
/// behind.
pub fn await_step<T: WireMessage>(
    subscriber: &Subscriber<T>,
    step: u64,
    timeout: Duration,
    shutdown: &Shutdown,
    stale: &mut u64,
) -> Result<Awaited<T>, ReceiveError> {
    let start = Instant::now();
    loop {
        // Consume wake-ups before draining: a message sent after the drain leaves its
        // wake-up pending, so the wait below returns at once instead of losing it.
        subscriber.consume_wakeups()?;
        while let Some(msg) = subscriber.receive()? {
            if msg.header().step >= step {
                return Ok(Awaited::Arrived(msg));
            }
            *stale += 1;
        }
        if shutdown.requested() {
            return Ok(Awaited::Shutdown);
        }
        let elapsed = start.elapsed();
        if elapsed >= timeout {
            return Ok(Awaited::TimedOut);
        }
        subscriber.wait_wakeup((timeout - elapsed).min(SHUTDOWN_POLL))?;
    }
}
