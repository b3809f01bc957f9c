//! Two buses (two prefixes, as two hosts have) joined by two real `tunnel` processes over
//! Zenoh on loopback TCP: what the allow-list names crosses, each way, in order and at once;
//! what it does not name stays home; the following side measures the clock; and a process
//! that follows the clock with no tunnel says what is missing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use harness::{bin, free_tcp_port, write_mission, ChildGuard, DomainGuard, TempDir};
use runtime::{monotonic_ns, Bus, BusConfig};
use shared_types::topics::{CLOCK_OFFSET, HEALTH, PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
use shared_types::{Health, PayloadObservation, VelocityCommand};

fn side(dir: &Path, name: &str, domain: &DomainGuard, tunnel: &str) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    write_mission(&d, domain.prefix(), tunnel).unwrap()
}

fn start(mission: &Path, domain: &DomainGuard) -> ChildGuard {
    ChildGuard::spawn(
        "tunnel",
        Command::new(bin("tunnel"))
            .arg("--config")
            .arg(mission)
            .args(["--prefix", domain.prefix()]),
    )
    .unwrap()
}

fn stop(mut child: ChildGuard) {
    child.signal(libc::SIGINT);
    let status = child
        .wait_timeout(Duration::from_secs(10))
        .expect("tunnel did not stop");
    assert!(status.success(), "tunnel exited with {status}");
}

/// Publishes an observation every 10 ms on `publisher` until `sub` has one; how long it took.
fn first_crossing(
    publisher: &mut runtime::Publisher<PayloadObservation>,
    sub: &runtime::Subscriber<PayloadObservation>,
    timeout: Duration,
) -> Duration {
    let t = Instant::now();
    while t.elapsed() < timeout {
        publisher.send(PayloadObservation::default()).unwrap();
        std::thread::sleep(Duration::from_millis(10));
        if sub.latest().unwrap().is_some() {
            return t.elapsed();
        }
    }
    panic!("no observation crossed in {timeout:?}");
}

/// Each observation crosses in order, woken, not polled; the p50 latency, µs (with a Health
/// sent beside each, which must not cross).
fn crossings(
    obs_pub: &mut runtime::Publisher<PayloadObservation>,
    health_pub: &mut runtime::Publisher<Health>,
    obs_sub: &runtime::Subscriber<PayloadObservation>,
) -> u64 {
    std::thread::sleep(Duration::from_millis(100));
    obs_sub.consume_wakeups().unwrap();
    obs_sub.latest().unwrap();
    let mut latencies_us = Vec::new();
    for step in 0..40u64 {
        let mut o = PayloadObservation::default();
        o.header.step = step;
        o.header.stamp_ns = monotonic_ns();
        obs_pub.send(o).unwrap();
        health_pub.send(Health::default()).unwrap();
        // Woken for it (a wake-up may come before its sample: wait again, never poll).
        let t = Instant::now();
        let got = loop {
            let woken = obs_sub.wait_wakeup(Duration::from_secs(1)).unwrap();
            obs_sub.consume_wakeups().unwrap();
            if let Some(m) = obs_sub.latest().unwrap() {
                break m;
            }
            assert!(
                woken,
                "observation {step} came with no wake-up, or not at all"
            );
            assert!(
                t.elapsed() < Duration::from_secs(1),
                "observation {step} lost"
            );
        };
        assert_eq!(got.header.step, step);
        latencies_us.push((monotonic_ns() - o.header.stamp_ns) / 1000);
        std::thread::sleep(Duration::from_millis(20));
    }
    latencies_us.sort_unstable();
    let p50 = latencies_us[latencies_us.len() / 2];
    eprintln!(
        "observation across the tunnel: p50 {p50} µs, max {} µs",
        latencies_us.last().unwrap()
    );
    p50
}

#[test]
fn the_named_topics_cross_each_way_at_once_and_nothing_else_does() {
    let dir = TempDir::new("tunnel").unwrap();
    let (drone, base) = (DomainGuard::new("tun_drone"), DomainGuard::new("tun_base"));
    let port = free_tcp_port().unwrap();
    let drone_mission = side(
        dir.path(),
        "drone",
        &drone,
        &format!(
            "[tunnel]\nlisten = [\"tcp/127.0.0.1:{port}\"]\nsend = [\"payload_observation\"]\n\
             receive = [\"velocity_command\"]\n"
        ),
    );
    let base_mission = side(
        dir.path(),
        "base",
        &base,
        &format!(
            "[clock]\nmode = \"realtime\"\nreference = \"tunnel\"\n\n[tunnel]\n\
             connect = [\"tcp/127.0.0.1:{port}\"]\nsend = [\"velocity_command\"]\n\
             receive = [\"payload_observation\"]\n"
        ),
    );
    // The base station first: it waits for the drone side, and connects once it is there.
    let base_tunnel = start(&base_mission, &base);
    std::thread::sleep(Duration::from_millis(500));
    let drone_tunnel = start(&drone_mission, &drone);

    let drone_bus = Bus::open(&BusConfig::with_prefix(drone.prefix()), "test_drone").unwrap();
    let base_bus = Bus::open(&BusConfig::with_prefix(base.prefix()), "test_base").unwrap();

    // The following side measures the clock (one host here: the offset is zero, within the
    // error the exchange bounds).
    let offsets = base_bus.subscriber(CLOCK_OFFSET, 4).unwrap();
    let t = Instant::now();
    let offset = loop {
        if let Some(o) = offsets.latest().unwrap() {
            break o;
        }
        assert!(
            t.elapsed() < Duration::from_secs(15),
            "no clock offset on the base bus"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        offset.offset_ns.unsigned_abs() <= offset.rtt_ns / 2 + 50_000,
        "{offset:?}"
    );

    let mut obs_pub = drone_bus.publisher(PAYLOAD_OBSERVATION).unwrap();
    let mut health_pub = drone_bus.publisher(HEALTH).unwrap();
    // Opened once the tunnel may have mirrored the service: the mirror has the topic's
    // settings, so the subscriber opens it as it would have created it.
    std::thread::sleep(Duration::from_millis(300));
    let obs_sub = base_bus.subscriber(PAYLOAD_OBSERVATION, 64).unwrap();
    let health_sub = base_bus.subscriber::<Health>(HEALTH, 16).unwrap();
    first_crossing(&mut obs_pub, &obs_sub, Duration::from_secs(10));

    let p50 = crossings(&mut obs_pub, &mut health_pub, &obs_sub);
    assert!(p50 < 50_000, "p50 {p50} µs: a crossing waited for a poll");

    // The other way: a command.
    let cmd_sub = drone_bus.subscriber(VELOCITY_COMMAND, 16).unwrap();
    let mut cmd_pub = base_bus.publisher(VELOCITY_COMMAND).unwrap();
    let t = Instant::now();
    let got = loop {
        let c = VelocityCommand {
            vx: 0.25,
            ..Default::default()
        };
        cmd_pub.send(c).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        if let Some(c) = cmd_sub.latest().unwrap() {
            break c;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "no command crossed");
    };
    assert_eq!(got.vx, 0.25);

    // Health is not on the list: none of the drone side's crossed (the base side's own
    // tunnel reports on it, so only the test's messages, with no process name, would tell).
    let mut foreign = 0;
    health_sub
        .drain(|h| foreign += usize::from(h.process.as_str().is_empty()))
        .unwrap();
    assert_eq!(foreign, 0, "the drone side's health crossed");

    drop((
        obs_pub, health_pub, obs_sub, health_sub, cmd_sub, cmd_pub, offsets,
    ));
    drop((drone_bus, base_bus));
    stop(base_tunnel);
    stop(drone_tunnel);
    harness::assert_domain_closes(drone.prefix());
    harness::assert_domain_closes(base.prefix());
}

#[test]
fn a_process_that_follows_the_clock_with_no_tunnel_says_what_is_missing() {
    let dir = TempDir::new("tunnel_none").unwrap();
    let domain = DomainGuard::new("tun_none");
    let mission = write_mission(
        dir.path(),
        domain.prefix(),
        "[clock]\nmode = \"realtime\"\nreference = \"tunnel\"\nfollow_timeout_s = 1.0\n",
    )
    .unwrap();
    let out = Command::new(bin("watchdog"))
        .arg("--config")
        .arg(&mission)
        .args(["--prefix", domain.prefix()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("no clock from the leading host after 1 s")
            && stderr.contains("is the tunnel running here"),
        "{stderr}"
    );
    harness::assert_domain_closes(domain.prefix());
}
