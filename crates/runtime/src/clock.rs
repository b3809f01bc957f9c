//! The clocks every real-time stamp is read from, and following another host's.
//!
//! A run's clock is one host's CLOCK_MONOTONIC. On the host that leads (the drone side, or
//! the only host) that is the clock itself; a host joined over the tunnel (the base station)
//! follows: [`follow`] sets the offset its tunnel measured, and [`monotonic_ns`] adds it, so
//! ticks, stamps and deadlines mean the same on both hosts (see [`crate::clock_follow`]).

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};

/// Whether this process follows another host's clock.
static FOLLOWING: AtomicBool = AtomicBool::new(false);
/// The leader's CLOCK_MONOTONIC minus this host's.
static OFFSET_NS: AtomicI64 = AtomicI64::new(0);
/// The leader's CLOCK_REALTIME minus this host's.
static WALL_OFFSET_NS: AtomicI64 = AtomicI64::new(0);
/// The latest run-clock reading handed out while following.
static LAST_NS: AtomicU64 = AtomicU64::new(0);

/// Nanoseconds on this host's own `CLOCK_MONOTONIC`: comparable across the processes of one
/// machine (unlike `Instant`, whose origin is private to a process), never stepped by NTP.
/// Only the clock handshake wants it; everything else reads [`monotonic_ns`].
pub fn host_monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux,
    // so the call cannot fail.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Nanoseconds on the run's monotonic clock: this host's, or the leader's while following.
/// Never goes back, even when a revised offset is smaller than the last.
pub fn monotonic_ns() -> u64 {
    let own = host_monotonic_ns();
    if !FOLLOWING.load(Ordering::Acquire) {
        return own;
    }
    let t = own.saturating_add_signed(OFFSET_NS.load(Ordering::Relaxed));
    LAST_NS.fetch_max(t, Ordering::Relaxed).max(t)
}

/// Nanoseconds since the Unix epoch on `CLOCK_REALTIME` (the leader's while following): for
/// log times that tools show as wall time, and that line up across hosts; never for
/// intervals (it can step).
pub fn realtime_ns() -> u64 {
    let own = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    own.saturating_add_signed(WALL_OFFSET_NS.load(Ordering::Relaxed))
}

/// From now on this process reads the leader's clocks: its monotonic clock is this host's
/// plus `offset_ns`, its wall clock this host's plus `wall_offset_ns`.
pub fn follow(offset_ns: i64, wall_offset_ns: i64) {
    OFFSET_NS.store(offset_ns, Ordering::Relaxed);
    WALL_OFFSET_NS.store(wall_offset_ns, Ordering::Relaxed);
    FOLLOWING.store(true, Ordering::Release);
}

/// Whether this process follows another host's clock.
pub fn is_following() -> bool {
    FOLLOWING.load(Ordering::Acquire)
}

#[cfg(test)]
mod tests {
    use super::*;

    // One test: the clock is process-wide state.
    #[test]
    fn following_adds_the_offset_and_never_goes_back() {
        assert!(!is_following());
        let own = host_monotonic_ns();
        assert!(monotonic_ns() >= own && monotonic_ns() < own + 1_000_000_000);
        let wall = realtime_ns();

        follow(5_000_000_000, -2_000_000_000);
        let t = monotonic_ns();
        assert!(
            t >= own + 5_000_000_000 && t < own + 6_000_000_000,
            "{t} vs {own}"
        );
        let w = realtime_ns();
        assert!(w + 2_000_000_000 >= wall && w < wall, "{w} vs {wall}");

        // A smaller offset (a better estimate) holds the clock until it catches up.
        follow(4_000_000_000, 0);
        let held = monotonic_ns();
        assert!(held >= t, "went back from {t} to {held}");
        assert!(host_monotonic_ns() + 4_000_000_000 < held);
    }
}
