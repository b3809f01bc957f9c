//! Real processes over real shared memory: this test binary re-executes itself as the
//! publisher process (`child_role`, selected by environment), and the test body is the
//! subscriber.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;
use std::time::{Duration, Instant};

use harness::{assert_domain_closes, wait_for_line, ChildGuard};
use runtime::{Bus, BusConfig, EventLoop, Flow, Input, LoopStats, Shutdown, Wake};
use shared_types::topics::{PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
use shared_types::{PayloadObservation, VelocityCommand};

const ROLE: &str = "LF_TEST_ROLE";

fn spawn_child(role: &str, prefix: &str, envs: &[(&str, String)]) -> ChildGuard {
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.args([
        "child_role",
        "--exact",
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ])
    .env(ROLE, role)
    .env("LF_PREFIX", prefix);
    for (k, v) in envs {
        cmd.env(k, v);
    }
    ChildGuard::spawn(role, &mut cmd).unwrap()
}

fn env_u64(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Entry point of the child processes; does nothing unless `LF_TEST_ROLE` is set.
#[test]
#[ignore = "child process of the other tests"]
fn child_role() {
    let Ok(role) = std::env::var(ROLE) else {
        return;
    };
    let prefix = std::env::var("LF_PREFIX").unwrap();
    match role.as_str() {
        "publisher" => {
            // Sends `LF_COUNT` observations at `LF_RATE_HZ` on an absolute schedule, tagged
            // with `LF_GEN` in frame_seq so the parent can tell restarted publishers apart.
            let count = env_u64("LF_COUNT", 100);
            let rate = env_u64("LF_RATE_HZ", 1000);
            let generation = env_u64("LF_GEN", 0);
            let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_publisher").unwrap();
            let mut publisher = bus.publisher(PAYLOAD_OBSERVATION).unwrap();
            assert!(publisher.wait_for_subscribers(1, Duration::from_secs(10)));
            println!("ready");
            let period = Duration::from_nanos(1_000_000_000 / rate);
            let start = Instant::now();
            for i in 0..count {
                let due = start + period * i as u32;
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                let mut msg = PayloadObservation {
                    frame_seq: generation,
                    u_px: i as f32,
                    ..Default::default()
                };
                msg.header.step = i;
                msg.header.stamp_ns = runtime::monotonic_ns();
                publisher.send(msg).unwrap();
            }
            println!("done {}", publisher.sent());
        }
        "signal_loop" => {
            let shutdown = Shutdown::install().unwrap();
            let bus = Bus::open(&BusConfig::with_prefix(&prefix), "signal_loop").unwrap();
            let sub = bus.subscriber(PAYLOAD_OBSERVATION, 8).unwrap();
            let mut stats = LoopStats::default();
            println!("ready");
            let exit = EventLoop::new()
                .input(Input::of(&sub))
                .interval(Duration::from_millis(100))
                .run(&shutdown, &mut stats, |_, _| Flow::Continue)
                .unwrap();
            println!("exit {exit:?}");
        }
        other => panic!("unknown role {other}"),
    }
}

#[test]
fn ten_thousand_messages_at_1khz_cross_processes_without_loss_or_reordering() {
    let domain = harness::DomainGuard::new("ipc10k");
    let prefix = domain.prefix().to_owned();
    {
        let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_subscriber").unwrap();
        let sub = bus.subscriber(PAYLOAD_OBSERVATION, 256).unwrap();
        let mut child = spawn_child(
            "publisher",
            &prefix,
            &[("LF_COUNT", "10000".into()), ("LF_RATE_HZ", "1000".into())],
        );
        let mut received = Vec::with_capacity(10_000);
        let shutdown = Shutdown::manual();
        let mut stats = LoopStats::default();
        let deadline = Instant::now() + Duration::from_secs(60);
        EventLoop::new()
            .input(Input::of(&sub).deadline(Some(Duration::from_secs(1))))
            .run(&shutdown, &mut stats, |wake, _| {
                if let Wake::Data(_) = wake {
                    sub.drain(|m| received.push(m.header.step)).unwrap();
                }
                if received.len() >= 10_000 || Instant::now() > deadline {
                    Flow::Stop
                } else {
                    Flow::Continue
                }
            })
            .unwrap();
        let status = child.wait_timeout(Duration::from_secs(10)).unwrap();
        assert!(status.success());
        assert_eq!(received.len(), 10_000, "messages lost");
        assert!(
            received.iter().enumerate().all(|(i, &s)| s == i as u64),
            "messages reordered or duplicated"
        );
        let s = sub.stats();
        assert_eq!((s.received, s.lost, s.reordered), (10_000, 0, 0));
    }
    assert_domain_closes(&prefix);
}

#[test]
fn a_paused_publisher_produces_missed_deadline_reports() {
    let domain = harness::DomainGuard::new("pause");
    let prefix = domain.prefix().to_owned();
    {
        let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_subscriber").unwrap();
        let sub = bus.subscriber(PAYLOAD_OBSERVATION, 256).unwrap();
        let count = 150u64;
        let mut child = spawn_child(
            "publisher",
            &prefix,
            &[
                ("LF_COUNT", count.to_string()),
                ("LF_RATE_HZ", "100".into()),
            ],
        );
        let deadline = Duration::from_millis(50);
        let mut received = 0u64;
        let mut paused_at: Option<Instant> = None;
        let mut resumed = false;
        let mut misses_while_paused = 0u64;
        let mut misses_before_pause = 0u64;
        let mut stats = LoopStats::default();
        let give_up = Instant::now() + Duration::from_secs(30);
        EventLoop::new()
            .input(Input::of(&sub).deadline(Some(deadline)))
            .run(&Shutdown::manual(), &mut stats, |wake, _| {
                match wake {
                    Wake::Data(_) => {
                        received += sub.drain(|_| {}).unwrap() as u64;
                        if received >= 20 && paused_at.is_none() {
                            child.signal(libc::SIGSTOP);
                            paused_at = Some(Instant::now());
                        }
                    }
                    Wake::MissedDeadline(_) => match paused_at {
                        None => misses_before_pause += 1,
                        Some(t) if !resumed => {
                            misses_while_paused += 1;
                            if t.elapsed() >= Duration::from_secs(1) {
                                child.signal(libc::SIGCONT);
                                resumed = true;
                            }
                        }
                        Some(_) => {}
                    },
                    Wake::Tick => {}
                }
                if received >= count || Instant::now() > give_up {
                    Flow::Stop
                } else {
                    Flow::Continue
                }
            })
            .unwrap();
        assert!(child
            .wait_timeout(Duration::from_secs(10))
            .unwrap()
            .success());
        assert!(resumed, "the pause never produced a missed deadline");
        // One second of silence against a 50 ms deadline: about 20 reports.
        assert!(
            (10..=25).contains(&misses_while_paused),
            "{misses_while_paused} missed-deadline reports during a 1 s pause"
        );
        assert_eq!(
            received, count,
            "messages after the pause must still arrive"
        );
        assert!(stats.missed_deadlines >= misses_while_paused + misses_before_pause);
    }
    assert_domain_closes(&prefix);
}

#[test]
fn a_killed_publisher_is_cleaned_up_and_a_restarted_one_reconnects() {
    let domain = harness::DomainGuard::new("kill9");
    let prefix = domain.prefix().to_owned();
    {
        let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_subscriber").unwrap();
        let sub = bus.subscriber(PAYLOAD_OBSERVATION, 256).unwrap();
        let receive_from = |generation: u64, n: usize| {
            let give_up = Instant::now() + Duration::from_secs(20);
            let mut got = 0;
            while got < n && Instant::now() < give_up {
                sub.wait_wakeup(Duration::from_millis(50)).unwrap();
                sub.drain(|m| got += usize::from(m.frame_seq == generation))
                    .unwrap();
            }
            got
        };
        let endless = [
            ("LF_COUNT", u32::MAX.to_string()),
            ("LF_RATE_HZ", "200".into()),
        ];

        let mut first = spawn_child(
            "publisher",
            &prefix,
            &[
                endless[0].clone(),
                endless[1].clone(),
                ("LF_GEN", "1".into()),
            ],
        );
        assert!(receive_from(1, 20) >= 20);
        first.kill(); // SIGKILL: no chance to clean up
        let dead = bus.cleanup_dead_nodes().unwrap();
        assert_eq!(dead.len(), 1, "{dead:?}");
        assert_eq!(dead[0].name, "test_publisher");
        assert!(dead[0].cleaned);
        assert_eq!(bus.alive_nodes().unwrap(), ["test_subscriber"]);

        let mut second = spawn_child(
            "publisher",
            &prefix,
            &[
                endless[0].clone(),
                endless[1].clone(),
                ("LF_GEN", "2".into()),
            ],
        );
        assert!(
            receive_from(2, 20) >= 20,
            "restarted publisher did not reconnect"
        );
        // A new publisher starts its own sequence: not counted as reordering.
        assert_eq!(sub.stats().reordered, 0);
        second.kill();
        let dead = bus.cleanup_dead_nodes().unwrap();
        assert_eq!(dead.len(), 1);
    }
    assert_domain_closes(&prefix);
}

fn shuts_down_gracefully_on(signal: i32) {
    let domain = harness::DomainGuard::new("signal");
    let prefix = domain.prefix().to_owned();
    let mut child = spawn_child("signal_loop", &prefix, &[]);
    let mut lines = child.stdout_lines().unwrap();
    assert!(wait_for_line(&mut lines, Duration::from_secs(10), |l| l
        .ends_with("ready"))
    .is_some());
    std::thread::sleep(Duration::from_millis(100));
    child.signal(signal);
    let status = child
        .wait_timeout(Duration::from_secs(2))
        .expect("no exit within 2 s");
    assert!(status.success(), "{status:?}");
    assert!(wait_for_line(&mut lines, Duration::from_secs(1), |l| l
        .ends_with("exit Shutdown"))
    .is_some());
    assert_domain_closes(&prefix);
}

#[test]
fn sigint_shuts_the_event_loop_down_gracefully() {
    shuts_down_gracefully_on(libc::SIGINT);
}

#[test]
fn sigterm_shuts_the_event_loop_down_gracefully() {
    shuts_down_gracefully_on(libc::SIGTERM);
}

#[test]
fn every_shared_memory_segment_and_iceoryx2_file_of_a_run_is_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let domain = harness::DomainGuard::new("ipc_perm");
    let prefix = domain.prefix().to_owned();
    {
        let bus = Bus::open(&BusConfig::with_prefix(&prefix), "perm").unwrap();
        let mut p = bus.publisher(VELOCITY_COMMAND).unwrap();
        let s = bus.subscriber(VELOCITY_COMMAND, 4).unwrap();
        p.send(VelocityCommand::default()).unwrap();
        assert!(s.receive().unwrap().is_some());
        let files = harness::leftovers(&prefix);
        assert!(files.len() >= 4, "{files:?}");
        for f in &files {
            // Sockets and regular files alike: no access for group or others, so no other
            // local user can publish a VelocityCommand or read one.
            let mode = std::fs::symlink_metadata(f).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "{} is {:o}", f.display(), mode & 0o777);
        }
    }
}
