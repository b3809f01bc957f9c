//! The real logger binary records what real publishers send; its file is read back with
//! the mcap crate.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use harness::{assert_domain_closes, wait_for_no_leftovers, write_mission, ChildGuard, TempDir};
use runtime::{Bus, BusConfig};
use shared_types::topics::{HEALTH, PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
use shared_types::{PayloadObservation, VelocityCommand};

const LOGGER: &str = env!("CARGO_BIN_EXE_logger");

fn start_logger(dir: &Path, prefix: &str, flush_period_s: f64) -> (ChildGuard, PathBuf) {
    let mission = write_mission(
        dir,
        prefix,
        &format!("[logger]\ndir = \"logs\"\nflush_period_s = {flush_period_s}\n"),
    )
    .unwrap();
    let output = dir.join("run.mcap");
    let mut cmd = Command::new(LOGGER);
    cmd.arg("--config")
        .arg(&mission)
        .arg("--output")
        .arg(&output);
    (ChildGuard::spawn("logger", &mut cmd).unwrap(), output)
}

/// SIGINT, as launch.sh stops it: the logger finishes its file and exits 0.
fn stop(logger: &mut ChildGuard) {
    logger.signal(libc::SIGINT);
    assert!(logger
        .wait_timeout(Duration::from_secs(10))
        .unwrap()
        .success());
}

/// What `logger info FILE` prints (it must succeed).
fn logger_info(file: &Path) -> String {
    let info = Command::new(LOGGER).arg("info").arg(file).output().unwrap();
    assert!(info.status.success(), "{info:?}");
    String::from_utf8(info.stdout).unwrap()
}

/// Publishes `n` observations and `n / 2` commands once the logger has subscribed.
fn publish(prefix: &str, n: u64) {
    let bus = Bus::open(&BusConfig::with_prefix(prefix), "test_publisher").unwrap();
    let mut obs = bus.publisher(PAYLOAD_OBSERVATION).unwrap();
    let mut cmd = bus.publisher(VELOCITY_COMMAND).unwrap();
    assert!(
        obs.wait_for_subscribers(1, Duration::from_secs(20)),
        "logger never subscribed"
    );
    assert!(cmd.wait_for_subscribers(1, Duration::from_secs(5)));
    for i in 0..n {
        let mut o = PayloadObservation {
            u_px: 100.0 + i as f32,
            v_px: 240.0,
            area_px: 350.0,
            ..Default::default()
        };
        o.header.step = i;
        o.header.stamp_ns = 1_000 + i;
        obs.send(o).unwrap();
        if i % 2 == 0 {
            let mut c = VelocityCommand {
                vx: 0.5,
                ..Default::default()
            };
            c.header.step = i;
            cmd.send(c).unwrap();
        }
        // About 1.5 kHz in all, six times the pipeline's own message rate; a burst of
        // thousands back to back may overflow the logger's buffer, which it then reports
        // as drops in its health (the publisher is never blocked).
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn the_log_read_back_holds_exactly_what_was_published() {
    let tmp = TempDir::new("logger").unwrap();
    let domain = harness::DomainGuard::new("logger");
    let prefix = domain.prefix().to_owned();
    let (mut logger, output) = start_logger(tmp.path(), &prefix, 1.0);
    let stdout = logger.stdout_lines().unwrap();
    publish(&prefix, 1000);
    std::thread::sleep(Duration::from_millis(300));
    logger.signal(libc::SIGINT);
    let status = logger
        .wait_timeout(Duration::from_secs(5))
        .expect("logger did not stop");
    assert!(status.success(), "{status:?}");
    // It names the file as it is on disk (renamed from `.part` once every topic was heard).
    let said: Vec<String> = stdout.map(Result::unwrap).collect();
    assert!(
        said.contains(&format!("log: {}", output.display())),
        "{said:?}"
    );

    let mut steps = Vec::new();
    let mut logger_dropped = None;
    let summary = flight_log::read_log(&output, |m| {
        if m.topic == HEALTH.info.name {
            let v: serde_json::Value = serde_json::from_slice(m.data).unwrap();
            if v["process"] == "logger" {
                logger_dropped = v["dropped_messages"].as_u64();
            }
        }
        if m.topic == PAYLOAD_OBSERVATION.info.name {
            let v: serde_json::Value = serde_json::from_slice(m.data).unwrap();
            let step = v["header"]["step"].as_u64().unwrap();
            assert_eq!(m.publish_time_ns, 1_000 + step);
            assert_eq!(v["u_px"].as_f64().unwrap(), 100.0 + step as f64);
            steps.push(step);
        }
    })
    .unwrap();
    assert!(summary.complete, "{summary}");
    assert_eq!(
        summary.count(PAYLOAD_OBSERVATION.info.name),
        1000,
        "{summary}"
    );
    assert_eq!(summary.count(VELOCITY_COMMAND.info.name), 500, "{summary}");
    let point2 = format!("{}/point2", PAYLOAD_OBSERVATION.info.name);
    assert_eq!(summary.count(&point2), 1000);
    assert!(
        summary.count(HEALTH.info.name) >= 2,
        "the logger reports its own health"
    );
    assert_eq!(steps, (0..1000).collect::<Vec<_>>());
    assert_eq!(
        logger_dropped,
        Some(0),
        "the logger's last health report counts no drops"
    );
    let channel = summary.channels.iter().find(|c| c.topic == point2).unwrap();
    assert_eq!(channel.schema, "foxglove.Point2");
    let run = &summary.metadata["run"];
    assert_eq!(run["seed"], "7");
    assert_eq!(run["prefix"], prefix);
    assert!(run["config"].contains("[logger]"));
    assert!(!run["git_describe"].is_empty());
    // The logger, last on the bus, closed the domain on its way out.
    assert!(wait_for_no_leftovers(&prefix, Duration::from_secs(2)).is_empty());

    // `logger info` shows the same counts.
    let text = logger_info(&output);
    let line = text
        .lines()
        .find(|l| {
            l.trim_start()
                .starts_with("latent_flight/velocity_command ")
        })
        .unwrap();
    assert!(line.contains(" 500 msgs"), "{text}");
    assert!(text.contains("complete: yes"), "{text}");
    assert!(
        text.contains("lost:     0 messages sent but not in the log\n"),
        "{text}"
    );
}

#[test]
fn a_logger_that_falls_behind_counts_every_message_it_lost() {
    let tmp = TempDir::new("logger_burst").unwrap();
    let domain = harness::DomainGuard::new("logger_burst");
    let prefix = domain.prefix().to_owned();
    let (mut logger, output) = start_logger(tmp.path(), &prefix, 1.0);
    let sent = 20_000u64;
    {
        let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_publisher").unwrap();
        let mut obs = bus.publisher(PAYLOAD_OBSERVATION).unwrap();
        assert!(obs.wait_for_subscribers(1, Duration::from_secs(20)));
        // Back to back, far beyond any real rate: the publisher must never block, so the
        // logger may lose messages, but it must count each one it lost.
        for i in 0..sent {
            let mut o = PayloadObservation::default();
            o.header.step = i;
            obs.send(o).unwrap();
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    stop(&mut logger);

    let mut dropped = None;
    let mut last_step = None;
    let summary = flight_log::read_log(&output, |m| {
        let v: serde_json::Value = serde_json::from_slice(m.data).unwrap();
        if m.topic == HEALTH.info.name && v["process"] == "logger" {
            dropped = v["dropped_messages"].as_u64();
        }
        if m.topic == PAYLOAD_OBSERVATION.info.name {
            last_step = v["header"]["step"].as_u64();
        }
    })
    .unwrap();
    let logged = summary.count(PAYLOAD_OBSERVATION.info.name);
    assert_eq!(
        last_step,
        Some(sent - 1),
        "the newest message always survives"
    );
    assert_eq!(
        logged + dropped.unwrap(),
        sent,
        "logged {logged}, dropped {dropped:?}"
    );
    // The log's own summary says so too, per topic, and `logger info` shows it.
    let loss = &summary.metadata[flight_log::LOSS_METADATA];
    let lost = sent - logged;
    assert_eq!(loss["total"], lost.to_string(), "{loss:?}");
    assert_eq!(loss[PAYLOAD_OBSERVATION.info.name], lost.to_string());
    let text = logger_info(&output);
    assert!(
        text.contains(&format!(
            "lost:     {lost} messages sent but not in the log"
        )),
        "{text}"
    );
    assert_domain_closes(&prefix);
}

/// Sends `n` commands from a publisher of its own on node `node`, then drops it after
/// `linger` (a dropped publisher's samples go with it: lingering lets a logger running
/// behind on a loaded machine read them first).
fn publish_commands(prefix: &str, node: &str, n: u64, linger: Duration) {
    let bus = Bus::open(&BusConfig::with_prefix(prefix), node).unwrap();
    let mut cmd = bus.publisher(VELOCITY_COMMAND).unwrap();
    assert!(cmd.wait_for_subscribers(1, Duration::from_secs(20)));
    for i in 0..n {
        let mut c = VelocityCommand::default();
        c.header.step = i;
        cmd.send(c).unwrap();
    }
    std::thread::sleep(linger);
}

#[test]
fn a_publisher_that_lived_and_died_while_the_logger_was_stopped_is_counted() {
    let tmp = TempDir::new("logger_unheard").unwrap();
    let domain = harness::DomainGuard::new("logger_unheard");
    let prefix = domain.prefix().to_owned();
    let (mut logger, output) = start_logger(tmp.path(), &prefix, 0.2);
    publish_commands(&prefix, "heard", 5, Duration::from_millis(500));
    logger.signal(libc::SIGSTOP);
    // A planner that starts, flies 7 ticks and dies before the logger runs again: no
    // sequence gap shows it (nothing of it reaches the logger), only its ledger.
    publish_commands(&prefix, "unheard", 7, Duration::ZERO);
    logger.signal(libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(500));
    stop(&mut logger);

    let summary = flight_log::read_log(&output, |_| {}).unwrap();
    let logged = summary.count(VELOCITY_COMMAND.info.name);
    let loss = &summary.metadata[flight_log::LOSS_METADATA];
    assert_eq!(
        loss[VELOCITY_COMMAND.info.name],
        (12 - logged).to_string(),
        "logged {logged} of 12: {loss:?}"
    );
    // The dropped publisher's samples went with it: the logger never heard it.
    assert_eq!(logged, 5, "{loss:?}");
    assert_eq!(loss[flight_log::LOSS_UNHEARD_PUBLISHERS], "1", "{loss:?}");
    assert_eq!(loss[flight_log::LOSS_UNHEARD_MESSAGES], "7", "{loss:?}");
    let text = logger_info(&output);
    assert!(
        text.contains("of them 7 from 1 publishers never heard"),
        "{text}"
    );
    assert_domain_closes(&prefix);
}

#[test]
fn a_sigkilled_logger_leaves_a_file_readable_up_to_its_last_flush() {
    let tmp = TempDir::new("logger_kill").unwrap();
    let domain = harness::DomainGuard::new("logger_kill");
    let prefix = domain.prefix().to_owned();
    let (mut logger, output) = start_logger(tmp.path(), &prefix, 0.2);
    publish(&prefix, 200);
    // Several flush periods pass after the last message: all of it is on disk.
    std::thread::sleep(Duration::from_millis(1000));
    logger.kill();

    let summary = flight_log::read_log(&output, |_| {}).unwrap();
    assert!(
        !summary.complete,
        "a killed writer cannot have written the footer"
    );
    assert_eq!(
        summary.count(PAYLOAD_OBSERVATION.info.name),
        200,
        "{summary}"
    );
    assert_eq!(summary.count(VELOCITY_COMMAND.info.name), 100, "{summary}");
    assert!(logger_info(&output).contains("complete: no"));

    // The dead logger's node is cleaned up with the domain.
    assert_domain_closes(&prefix);
}

#[test]
fn logger_info_on_a_file_that_is_not_mcap_names_the_file() {
    let tmp = TempDir::new("logger_bad").unwrap();
    let bad = tmp.path().join("notes.mcap");
    std::fs::write(&bad, "not a log").unwrap();
    let out = Command::new(LOGGER).arg("info").arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("notes.mcap") && err.contains("not an mcap file"),
        "{err}"
    );

    let missing = tmp.path().join("missing.mcap");
    let out = Command::new(LOGGER)
        .arg("info")
        .arg(&missing)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.mcap"));
}

#[test]
fn a_bad_config_stops_the_logger_with_an_error_naming_file_and_key() {
    let tmp = TempDir::new("logger_cfg").unwrap();
    let domain = harness::DomainGuard::new("logger_cfg");
    let prefix = domain.prefix().to_owned();
    let mission = write_mission(
        tmp.path(),
        &prefix,
        "[logger]\ndir = \"logs\"\nflush_period_s = 1.0\nflush_every = 3\n",
    )
    .unwrap();
    let out = Command::new(LOGGER)
        .arg("--config")
        .arg(&mission)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("mission.toml") && err.contains("logger.flush_every"),
        "{err}"
    );
    assert!(
        !tmp.path().join("logs").exists(),
        "no log is started on a bad config"
    );
}

/// A live view asked of a logger built without it is refused before anything starts, with
/// the command that builds it.
#[cfg(not(feature = "live"))]
#[test]
fn a_live_view_without_the_feature_is_refused_with_the_command_that_builds_it() {
    let tmp = TempDir::new("logger_nolive").unwrap();
    let domain = harness::DomainGuard::new("logger_nolive");
    let mission = write_mission(
        tmp.path(),
        domain.prefix(),
        "[logger]\ndir = \"logs\"\nflush_period_s = 1.0\nlive = \"127.0.0.1:0\"\n",
    )
    .unwrap();
    let out = Command::new(LOGGER)
        .arg("--config")
        .arg(&mission)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("logger.live") && err.contains("--features live"),
        "{err}"
    );
    assert!(!tmp.path().join("logs").exists());
}

/// Room the full-disk test leaves the log file beyond its size once the logger runs: a few
/// flushes.
const ROOM_BYTES: u64 = 16 * 1024;

/// A full disk (a file-size limit, `RLIMIT_FSIZE`, set once the logger runs, stands in for
/// it: a write beyond it fails as on a full disk): the logger ends with an error that names
/// the file and says what it still holds, and the file reads back up to its last flush.
#[test]
fn a_full_disk_ends_the_logger_with_an_error_naming_the_file_and_keeps_what_was_flushed() {
    use std::os::unix::process::CommandExt;
    let tmp = TempDir::new("logger_full").unwrap();
    let domain = harness::DomainGuard::new("logger_full");
    let prefix = domain.prefix().to_owned();
    let mission = write_mission(
        tmp.path(),
        &prefix,
        "[logger]\ndir = \"logs\"\nflush_period_s = 0.1\n",
    )
    .unwrap();
    let output = tmp.path().join("full.mcap");
    let stderr = tmp.path().join("logger.err");
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_health").unwrap();
    let health = bus.subscriber(HEALTH, 16).unwrap();
    let mut cmd = Command::new(LOGGER);
    cmd.arg("--config")
        .arg(&mission)
        .arg("--output")
        .arg(&output)
        .stderr(std::fs::File::create(&stderr).unwrap());
    // SAFETY: between fork and exec the closure makes one async-signal-safe call. A real
    // full disk fails the write (ENOSPC); a file-size limit also raises SIGXFSZ, which
    // would kill the logger instead.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    let mut logger = ChildGuard::spawn("logger", &mut cmd).unwrap();
    // Its first Health: every shared memory segment of its own is made (the limit would
    // refuse those too).
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while !health.drain(|_| {}).is_ok_and(|n| n > 0 && output.exists()) {
        assert!(
            std::time::Instant::now() < deadline,
            "the logger never reported"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let limit = std::fs::metadata(&output).unwrap().len() + ROOM_BYTES;
    let rlimit = libc::rlimit {
        rlim_cur: limit,
        rlim_max: limit,
    };
    // SAFETY: a plain system call on the child's pid with a valid rlimit.
    let set = unsafe {
        libc::prlimit(
            logger.pid(),
            libc::RLIMIT_FSIZE,
            &rlimit,
            std::ptr::null_mut(),
        )
    };
    assert_eq!(set, 0, "{}", std::io::Error::last_os_error());
    // Observations until the file is full and the logger ends (a few hundred).
    let mut obs = bus.publisher(PAYLOAD_OBSERVATION).unwrap();
    assert!(obs.wait_for_subscribers(1, Duration::from_secs(20)));
    let mut ended = None;
    for i in 0..20_000u64 {
        let mut o = PayloadObservation {
            u_px: 100.0 + (i % 400) as f32,
            v_px: 240.0,
            area_px: 350.0,
            ..Default::default()
        };
        o.header.step = i;
        obs.send(o).unwrap();
        std::thread::sleep(Duration::from_millis(1));
        if i % 50 == 49 {
            ended = logger.wait_timeout(Duration::ZERO);
            if ended.is_some() {
                break;
            }
        }
    }
    let status = ended
        .or_else(|| logger.wait_timeout(Duration::from_secs(10)))
        .expect("the logger did not end when its writes failed");
    assert!(!status.success(), "{status:?}");
    let err = std::fs::read_to_string(&stderr).unwrap();
    assert!(
        err.contains("full.mcap") && err.contains("holds what was flushed before"),
        "{err}"
    );
    let mut observations = 0;
    let summary = flight_log::read_log(&output, |m| {
        observations += usize::from(m.topic == PAYLOAD_OBSERVATION.info.name);
    })
    .unwrap();
    assert!(observations > 0, "nothing flushed was kept: {summary}");
    assert!(!summary.complete, "{summary}");
    assert!(std::fs::metadata(&output).unwrap().len() <= limit);
}
