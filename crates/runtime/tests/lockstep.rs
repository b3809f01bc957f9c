//! Lockstep: the loop advances when the awaited tick's message arrives.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use runtime::lockstep::{await_step, Awaited};
use runtime::{Bus, BusConfig, Shutdown};
use shared_types::topics::VELOCITY_COMMAND;
use shared_types::VelocityCommand;

fn command(step: u64) -> VelocityCommand {
    let mut c = VelocityCommand {
        vx: step as f32,
        ..Default::default()
    };
    c.header.step = step;
    c
}

#[test]
fn await_step_returns_the_awaited_tick_skipping_stale_ones_and_times_out_otherwise() {
    let domain = harness::DomainGuard::new("lockstep");
    let prefix = domain.prefix().to_owned();
    {
        let cfg = BusConfig::with_prefix(&prefix);
        let world = Bus::open(&cfg, "world").unwrap();
        let sub = world.subscriber(VELOCITY_COMMAND, 16).unwrap();
        let shutdown = Shutdown::manual();
        let mut stale = 0;

        // Two late answers for earlier ticks, then, a little later, the one awaited.
        let (sent_early, early) = std::sync::mpsc::channel();
        let planner_cfg = cfg.clone();
        let planner = std::thread::spawn(move || {
            let bus = Bus::open(&planner_cfg, "planner").unwrap();
            let mut publisher = bus.publisher(VELOCITY_COMMAND).unwrap();
            assert!(publisher.wait_for_subscribers(1, Duration::from_secs(5)));
            publisher.send(command(3)).unwrap();
            publisher.send(command(4)).unwrap();
            sent_early.send(()).unwrap();
            std::thread::sleep(Duration::from_millis(100));
            publisher.send(command(5)).unwrap();
        });
        early.recv().unwrap();
        let got = await_step(&sub, 5, Duration::from_secs(5), &shutdown, &mut stale).unwrap();
        let Awaited::Arrived(c) = got else {
            panic!("expected tick 5, got {got:?}");
        };
        assert_eq!((c.header.step, c.vx, c.header.seq), (5, 5.0, 2));
        assert_eq!(stale, 2);
        planner.join().unwrap();

        // Nothing for tick 6: a timeout, not a hang.
        let start = Instant::now();
        let got = await_step(&sub, 6, Duration::from_millis(200), &shutdown, &mut stale).unwrap();
        assert_eq!(got, Awaited::TimedOut);
        assert!(start.elapsed() >= Duration::from_millis(200));

        shutdown.request();
        let got = await_step(&sub, 6, Duration::from_secs(5), &shutdown, &mut stale).unwrap();
        assert_eq!(got, Awaited::Shutdown);
    }
    harness::assert_domain_closes(&prefix);
}
