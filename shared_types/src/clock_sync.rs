//! [`ClockProbe`], [`ClockReply`] and [`ClockOffset`]: how a host that joins a run over the network (the base
//! station) runs on the clock of the host that owns the drone.
//!
//! Ticks, stamps and deadlines are CLOCK_MONOTONIC nanoseconds, which differ between hosts.
//! One host leads (the drone side: the camera and the drone's deadlines are there); the
//! other's tunnel probes it, NTP-style, and publishes the offset on its own bus, where every
//! process adds it to its clock. So every rule that compares a stamp with "now" holds across
//! the hosts as on one.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_struct! {
    /// A probe of the clock handshake, from the host that follows the run's clock.
    #[type_name("latent_flight::ClockProbe::v1")]
    pub message struct ClockProbe {
        /// Common header (on the sender's clock).
        pub header: Header [""],
        /// The probing host's id (its tunnel's), so that each follower takes only its replies.
        pub follower: u64 [""],
        /// When the probe left: the follower's own CLOCK_MONOTONIC (t1).
        pub origin_ns: u64 ["ns"],
    }
}

wire_struct! {
    /// The leading host's answer to a [`ClockProbe`], the probe's fields echoed.
    #[type_name("latent_flight::ClockReply::v1")]
    pub message struct ClockReply {
        /// Common header (on the leader's clock).
        pub header: Header [""],
        /// The probe's `follower`.
        pub follower: u64 [""],
        /// The probe's `origin_ns` (t1, the follower's clock).
        pub origin_ns: u64 ["ns"],
        /// When the probe arrived: the leader's CLOCK_MONOTONIC (t2).
        pub receive_ns: u64 ["ns"],
        /// When the reply left: the leader's CLOCK_MONOTONIC (t3).
        pub transmit_ns: u64 ["ns"],
        /// The leader's CLOCK_REALTIME minus its CLOCK_MONOTONIC at t3: its wall clock, for
        /// log times that line up across hosts.
        pub leader_wall_minus_mono_ns: i64 ["ns"],
    }
}

wire_struct! {
    /// The following host's best estimate of the leader's clock, published on its own bus
    /// by its tunnel; every process there reads its clock through it.
    #[type_name("latent_flight::ClockOffset::v2")]
    pub message struct ClockOffset {
        /// Common header (on the leader's clock).
        pub header: Header [""],
        /// Leader's CLOCK_MONOTONIC minus this host's, from the fastest recent exchange.
        pub offset_ns: i64 ["ns"],
        /// Leader's CLOCK_REALTIME minus this host's.
        pub wall_offset_ns: i64 ["ns"],
        /// Round trip of the exchange the offset came from; the offset is within half of it.
        pub rtt_ns: u64 ["ns"],
        /// Exchanges completed so far.
        pub exchanges: u64 [""],
        /// Round trip of the exchange just completed: what the two tunnels add both ways,
        /// as their own probes see it (no other process on its path).
        pub last_rtt_ns: u64 ["ns"],
    }
}
