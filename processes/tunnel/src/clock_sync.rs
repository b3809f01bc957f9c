//! The clock handshake's arithmetic: NTP's four timestamps, and the offset taken from the
//! fastest of the recent exchanges (the one least skewed by queueing on the way).

use shared_types::{ClockOffset, ClockProbe, ClockReply};

/// Exchanges the estimate is chosen from: at 2 Hz, the last 8 s.
pub const WINDOW: usize = 16;

/// One completed exchange.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exchange {
    /// Leader's CLOCK_MONOTONIC minus the follower's.
    pub offset_ns: i64,
    /// Leader's CLOCK_REALTIME minus the follower's.
    pub wall_offset_ns: i64,
    /// Time on the wire both ways (the leader's time between receipt and reply taken out).
    pub rtt_ns: u64,
}

/// The exchange a reply completes, arriving at the follower's `arrival_ns` (its
/// CLOCK_MONOTONIC, t4) when its wall clock reads `wall_minus_mono_ns` ahead of it.
pub fn exchange(reply: &ClockReply, arrival_ns: u64, wall_minus_mono_ns: i64) -> Exchange {
    let (t1, t2, t3, t4) = (
        i128::from(reply.origin_ns),
        i128::from(reply.receive_ns),
        i128::from(reply.transmit_ns),
        i128::from(arrival_ns),
    );
    let rtt = ((t4 - t1) - (t3 - t2)).max(0);
    let offset = ((t2 - t1) + (t3 - t4)) / 2;
    // The leader's wall clock at t3 against the follower's at the same instant.
    let wall =
        offset + i128::from(reply.leader_wall_minus_mono_ns) - i128::from(wall_minus_mono_ns);
    Exchange {
        offset_ns: offset as i64,
        wall_offset_ns: wall as i64,
        rtt_ns: rtt as u64,
    }
}

/// The leader's reply to `probe`, received at `receive_ns` and sent at `transmit_ns` (its
/// CLOCK_MONOTONIC), its wall clock `wall_minus_mono_ns` ahead.
pub fn reply(
    probe: &ClockProbe,
    receive_ns: u64,
    transmit_ns: u64,
    wall_minus_mono_ns: i64,
) -> ClockReply {
    let mut r = ClockReply {
        follower: probe.follower,
        origin_ns: probe.origin_ns,
        receive_ns,
        transmit_ns,
        leader_wall_minus_mono_ns: wall_minus_mono_ns,
        ..Default::default()
    };
    r.header.stamp_ns = transmit_ns;
    r
}

/// The follower's estimate: the fastest exchange of the last [`WINDOW`].
#[derive(Debug, Clone, Default)]
pub struct OffsetEstimator {
    recent: std::collections::VecDeque<Exchange>,
    exchanges: u64,
}

impl OffsetEstimator {
    /// Takes an exchange; returns the estimate it leaves.
    pub fn add(&mut self, x: Exchange) -> ClockOffset {
        if self.recent.len() == WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(x);
        self.exchanges += 1;
        self.estimate().unwrap_or_default()
    }

    /// The estimate, once an exchange completed (`last_rtt_ns` is the newest exchange's).
    pub fn estimate(&self) -> Option<ClockOffset> {
        let best = self.recent.iter().min_by_key(|x| x.rtt_ns)?;
        Some(ClockOffset {
            offset_ns: best.offset_ns,
            wall_offset_ns: best.wall_offset_ns,
            rtt_ns: best.rtt_ns,
            exchanges: self.exchanges,
            last_rtt_ns: self.recent.back().map_or(0, |x| x.rtt_ns),
            ..Default::default()
        })
    }
}

/// This process's CLOCK_REALTIME minus its host's CLOCK_MONOTONIC, ns (taken together).
pub fn host_wall_minus_mono_ns() -> i64 {
    let mono = runtime::host_monotonic_ns();
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0);
    (wall - i128::from(mono)) as i64
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// An exchange between clocks `offset` apart (leader ahead), `out`/`back` ns on the wire.
    fn simulate(t1: u64, offset: i64, out: u64, hold: u64, back: u64) -> Exchange {
        let probe = ClockProbe {
            follower: 7,
            origin_ns: t1,
            ..Default::default()
        };
        let t2 = (t1 + out).saturating_add_signed(offset);
        let r = reply(&probe, t2, t2 + hold, 1_000);
        let t4 = t1 + out + hold + back;
        exchange(&r, t4, 400)
    }

    #[test]
    fn a_symmetric_exchange_gives_the_offset_exactly_and_the_wall_offset_with_it() {
        let x = simulate(10_000_000_000, 3_600_000_000_000, 150_000, 40_000, 150_000);
        assert_eq!(x.offset_ns, 3_600_000_000_000);
        assert_eq!(x.rtt_ns, 300_000);
        // Leader's wall clock 1000 ns ahead of its monotonic, the follower's 400.
        assert_eq!(x.wall_offset_ns, 3_600_000_000_000 + 600);
        // A follower ahead of the leader: a negative offset.
        let y = simulate(7_200_000_000_000, -3_600_000_000_000, 100, 0, 100);
        assert_eq!(y.offset_ns, -3_600_000_000_000);
    }

    #[test]
    fn the_fastest_recent_exchange_wins_and_its_error_is_within_half_its_round_trip() {
        let mut est = OffsetEstimator::default();
        let offset = 5_000_000_000;
        // Queueing on the way out skews an exchange by half the extra delay.
        let slow = est.add(simulate(1_000, offset, 20_000_000, 0, 100_000));
        assert_eq!(slow.offset_ns, offset + 9_950_000);
        assert!((slow.offset_ns - offset).unsigned_abs() <= slow.rtt_ns / 2);
        let fast = est.add(simulate(2_000, offset, 120_000, 0, 100_000));
        assert_eq!((fast.offset_ns - offset, fast.exchanges), (10_000, 2));
        // A slower one after it leaves the estimate alone.
        let after = est.add(simulate(3_000, offset, 5_000_000, 0, 100_000));
        assert_eq!(after.rtt_ns, fast.rtt_ns);
        // ...while saying what the newest took.
        assert_eq!(after.last_rtt_ns, 5_100_000);
        // ...until the fast one leaves the window.
        for i in 0..WINDOW as u64 {
            est.add(simulate(4_000 + i, offset, 1_000_000, 0, 1_000_000));
        }
        assert_eq!(est.estimate().unwrap().rtt_ns, 2_000_000);
    }
}
