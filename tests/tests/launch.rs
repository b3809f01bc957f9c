//! scripts/launch.sh runs the process set of a mission file: the real binaries, the real
//! bus, a real log.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use harness::{bin, bin_dir, wait_for_line, workspace_root, ChildGuard, TempDir};

fn mission(dir: &Path, prefix: &str, probe_s: f64, duration: Option<f64>) -> PathBuf {
    let iox = workspace_root().join("config/iceoryx2.toml");
    let duration = duration
        .map(|d| format!("duration_s = {d}\n"))
        .unwrap_or_default();
    let text = format!(
        r#"[launch]
processes = ["logger", "bus_probe"]
seed = 3
{duration}
[bus]
prefix = "{prefix}"
iceoryx2_config = "{}"

[logger]
dir = "logs"
flush_period_s = 0.5

[bus_probe]
duration_s = {probe_s}
"#,
        iox.display()
    );
    let path = dir.join("mission.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn launch(config: &Path) -> Command {
    // The binaries are built by `cargo build --workspace --bins`; make sure of it here, with a
    // clear message, rather than letting launch.sh fail on a missing one.
    bin("logger");
    bin("bus_probe");
    let mut cmd = Command::new(workspace_root().join("scripts/launch.sh"));
    cmd.arg("--config")
        .arg(config)
        .arg("--no-build")
        .env("LF_BIN_DIR", bin_dir());
    cmd
}

fn sent_counts(stdout: &str) -> BTreeMap<String, u64> {
    stdout
        .lines()
        .filter_map(|l| {
            let mut it = l.strip_prefix("sent ")?.split(' ');
            Some((it.next()?.to_owned(), it.next()?.parse().ok()?))
        })
        .collect()
}

fn log_path(stdout: &str) -> PathBuf {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("log: "))
        .expect("no log: line");
    PathBuf::from(line.trim_start_matches("log: "))
}

#[test]
fn launch_runs_the_process_set_and_the_log_holds_everything_sent() {
    let tmp = TempDir::new("launch").unwrap();
    let domain = harness::DomainGuard::new("launch");
    let prefix = domain.prefix().to_owned();
    let config = mission(tmp.path(), &prefix, 1.5, None);
    let out = launch(&config).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");

    let sent = sent_counts(&stdout);
    assert_eq!(
        sent.len(),
        shared_types::topics::ALL_TOPICS.len(),
        "{stdout}"
    );
    let log = log_path(&stdout);
    assert!(
        log.starts_with(tmp.path().join("logs")),
        "{}",
        log.display()
    );
    let summary = flight_log::read_log(&log, |_| {}).unwrap();
    assert!(summary.complete);
    for (topic, n) in &sent {
        if topic == "latent_flight/health" || topic == "latent_flight/log" {
            // The logger's own reports and log lines come on top of the probe's.
            assert!(summary.count(topic) > *n, "{topic}");
        } else {
            assert_eq!(summary.count(topic), *n, "{topic}: {summary}");
        }
    }
    assert!(
        sent["latent_flight/payload_observation"] >= 40,
        "30 Hz for 1.5 s"
    );
    assert_eq!(summary.metadata["run"]["seed"], "3");
    // Every iceoryx2 file of the run's prefix is gone.
    assert!(harness::wait_for_no_leftovers(&prefix, Duration::from_secs(2)).is_empty());
}

#[test]
fn sigint_to_launch_stops_every_process_cleanly_and_finishes_the_log() {
    let tmp = TempDir::new("launch_int").unwrap();
    let domain = harness::DomainGuard::new("launch_int");
    let prefix = domain.prefix().to_owned();
    let config = mission(tmp.path(), &prefix, 60.0, None);
    // A group of its own, killed whole (with the processes launch.sh runs in sessions of
    // their own) if the test fails.
    let mut child = ChildGuard::spawn_group(
        "launch.sh",
        launch(&config).stdout(std::process::Stdio::piped()),
    )
    .unwrap();
    let mut lines = child.stdout_lines().unwrap();
    // Let the run get going: the log file appears once the logger is recording.
    let logs = tmp.path().join("logs");
    let start = Instant::now();
    while std::fs::read_dir(&logs).map_or(true, |mut d| d.next().is_none()) {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1000));
    let signalled = Instant::now();
    child.signal(libc::SIGINT);
    let status = child
        .wait_timeout(Duration::from_secs(10))
        .expect("launch.sh hung");
    let took = signalled.elapsed();
    assert!(status.success(), "{status:?}");
    assert!(took < Duration::from_secs(3), "stopping took {took:?}");
    let log = wait_for_line(&mut lines, Duration::from_secs(1), |l| {
        l.starts_with("log: ")
    })
    .map(|l| PathBuf::from(l.trim_start_matches("log: ")))
    .expect("no log: line");
    let summary = flight_log::read_log(&log, |_| {}).unwrap();
    assert!(summary.complete, "{summary}");
    assert!(summary.count("latent_flight/payload_observation") > 10);
    assert!(harness::wait_for_no_leftovers(&prefix, Duration::from_secs(2)).is_empty());
}

#[test]
fn launch_exits_non_zero_when_a_process_fails_and_still_keeps_the_log() {
    let tmp = TempDir::new("launch_fail").unwrap();
    let domain = harness::DomainGuard::new("launch_fail");
    let prefix = domain.prefix().to_owned();
    // A negative duration is rejected by bus_probe's config validation.
    let config = mission(tmp.path(), &prefix, -1.0, Some(3.0));
    let out = launch(&config).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stdout}\n{stderr}");
    assert!(stderr.contains("bus_probe.duration_s"), "{stderr}");
    assert!(
        stderr.contains("failed: bus_probe (exit status: 1)"),
        "{stderr}"
    );
    let summary = flight_log::read_log(&log_path(&stdout), |_| {}).unwrap();
    assert!(summary.complete);
    assert!(harness::wait_for_no_leftovers(&prefix, Duration::from_secs(2)).is_empty());
}

#[test]
fn launch_rejects_a_missing_config_and_unknown_flags() {
    let out = Command::new(workspace_root().join("scripts/launch.sh"))
        .args(["--config", "/nonexistent/mission.toml", "--no-build"])
        .env("LF_BIN_DIR", bin_dir())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/mission.toml"));
    let out = Command::new(workspace_root().join("scripts/launch.sh"))
        .args(["--frobnicate"])
        .env("LF_BIN_DIR", bin_dir())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--frobnicate"));
}
