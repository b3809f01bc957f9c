//! The drone side's command rules: a command flies until its deadline, then hover; old and
//! far-future ticks, late and non-finite commands never fly; a far-future deadline is
//! clamped.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use runtime::{CommandWatchdog, Rejected};
use shared_types::VelocityCommand;

const T: u64 = 250_000_000;

fn cmd(step: u64, vx: f32, deadline_ns: u64) -> VelocityCommand {
    let mut c = VelocityCommand {
        vx,
        deadline_ns,
        ..Default::default()
    };
    c.header.step = step;
    c
}

#[test]
fn a_command_flies_until_its_deadline_then_the_drone_hovers() {
    let mut w = CommandWatchdog::new(T);
    let t0 = 10 * T;
    assert_eq!(
        w.current(t0),
        None,
        "nothing flies before the first command"
    );
    assert_eq!(w.expiries, 0, "no stream has stopped yet");
    w.offer(&cmd(10, 0.5, t0 + 1_000), t0 + 100).unwrap();
    assert_eq!(w.current(t0 + 999), Some([0.5, 0.0, 0.0]));
    assert_eq!(w.current(t0 + 1_000), None);
    assert_eq!(w.current(t0 + 2_000), None);
    assert_eq!(w.expiries, 1, "one stop of the stream, counted once");
    w.offer(&cmd(11, -0.2, t0 + 5_000), t0 + 2_000).unwrap();
    assert_eq!(w.current(t0 + 2_001), Some([-0.2, 0.0, 0.0]));
    assert_eq!(w.last_step(), Some(11));
}

#[test]
fn old_ticks_future_ticks_late_and_non_finite_commands_are_rejected_and_counted() {
    let mut w = CommandWatchdog::new(T);
    let now = 10 * T + 1_000;
    w.offer(&cmd(10, 0.5, now + T), now).unwrap();
    // A planner answering an old tick (or a duplicate) never drives the drone.
    assert_eq!(w.offer(&cmd(9, 1.0, now + T), now), Err(Rejected::OldTick));
    assert_eq!(w.offer(&cmd(10, 1.0, now + T), now), Err(Rejected::OldTick));
    // Nor does a tick from the far future, which would lock out every honest one after it.
    assert_eq!(
        w.offer(&cmd(1_000, 1.0, now + T), now),
        Err(Rejected::FutureTick)
    );
    assert_eq!(w.offer(&cmd(11, 1.0, now - 1), now), Err(Rejected::Late));
    assert_eq!(
        w.offer(&cmd(11, f32::NAN, now + T), now),
        Err(Rejected::NotFinite)
    );
    assert_eq!(
        w.current(now + 1),
        Some([0.5, 0.0, 0.0]),
        "the last good one flies"
    );
    w.offer(&cmd(12, 0.1, now + T), now).unwrap();
    assert_eq!(
        (
            w.old_ticks,
            w.future_ticks,
            w.late,
            w.not_finite,
            w.rejected()
        ),
        (2, 1, 1, 1, 5)
    );
}

#[test]
fn a_deadline_far_in_the_future_holds_two_periods_at_most() {
    let mut w = CommandWatchdog::new(T);
    w.offer(&cmd(1, 0.3, u64::MAX), 1_000).unwrap();
    assert_eq!(w.valid_until_ns(), 1_000 + 2 * T);
    assert!(w.current(1_000 + 2 * T - 1).is_some());
    assert!(w.current(1_000 + 2 * T).is_none());
}
