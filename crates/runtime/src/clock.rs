//! The monotonic clock every real-time stamp is read from.

/// Nanoseconds on `CLOCK_MONOTONIC`: comparable across the processes of one machine (unlike
/// `Instant`, whose origin is private to a process), never stepped by NTP.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux,
    // so the call cannot fail.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
