//! tello_link against a scripted drone on loopback: it refuses what a flight-safety reviewer
//! would have it refuse.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::net::UdpSocket;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use harness::{write_mission, DomainGuard, TempDir};

const LINK: &str = env!("CARGO_BIN_EXE_tello_link");

fn state(battery: u32) -> String {
    format!(
        "pitch:0;roll:0;yaw:0;vgx:0;vgy:0;vgz:0;templ:40;temph:42;tof:10;h:0;bat:{battery};\
         baro:150.00;time:0;agx:0.00;agy:0.00;agz:-1000.00;\r\n"
    )
}

/// A scripted drone on loopback: answers `ok` to every command but `rc`, streams `state`
/// (if any) to the link's state port, and records what it heard; an impostor on another
/// loopback address may stream a different state.
struct FakeDrone {
    stop: Arc<AtomicBool>,
    heard: Arc<Mutex<Vec<String>>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl FakeDrone {
    fn start(
        drone: UdpSocket,
        state_port: u16,
        state: Option<String>,
        impostor: Option<String>,
    ) -> Self {
        drone
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let heard = Arc::new(Mutex::new(Vec::<String>::new()));
        let thread = {
            let (stop, heard) = (stop.clone(), heard.clone());
            std::thread::spawn(move || {
                let other = UdpSocket::bind("127.0.0.2:0").unwrap();
                let mut buf = [0u8; 256];
                while !stop.load(Ordering::SeqCst) {
                    if let Some(s) = &impostor {
                        let _ = other.send_to(s.as_bytes(), ("127.0.0.1", state_port));
                    }
                    if let Some(s) = &state {
                        let _ = drone.send_to(s.as_bytes(), ("127.0.0.1", state_port));
                    }
                    if let Ok((n, from)) = drone.recv_from(&mut buf) {
                        let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                        heard.lock().unwrap().push(text.clone());
                        if !text.starts_with("rc") {
                            let _ = drone.send_to(b"ok", from);
                        }
                    }
                }
            })
        };
        Self {
            stop,
            heard,
            thread: Some(thread),
        }
    }

    /// Stops the drone; what it heard.
    fn finish(mut self) -> Vec<String> {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
        std::mem::take(&mut *self.heard.lock().unwrap())
    }
}

/// A mission whose link flies `drone`, its state on a free loopback port (returned).
fn link_mission(
    dir: &std::path::Path,
    prefix: &str,
    drone: &UdpSocket,
    extra: &str,
) -> (std::path::PathBuf, u16) {
    let state_port = harness::free_udp_port().unwrap();
    let config = write_mission(
        dir,
        prefix,
        &format!(
            "[clock]\nmode = \"realtime\"\n\n[tello_link]\ndrone = \"{}\"\ncommand_bind = \
             \"127.0.0.1:0\"\nstate_bind = \"127.0.0.1:{state_port}\"\n{extra}",
            drone.local_addr().unwrap()
        ),
    )
    .unwrap();
    (config, state_port)
}

#[test]
fn state_from_another_address_is_ignored_and_a_low_battery_refuses_take_off() {
    let tmp = TempDir::new("link_battery").unwrap();
    let domain = DomainGuard::new("link_battery");
    let drone = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (config, state_port) = link_mission(
        tmp.path(),
        domain.prefix(),
        &drone,
        "min_battery_pct = 30.0\n",
    );
    // The drone streams 15 % battery; an impostor on another loopback address streams 90 %.
    let fake = FakeDrone::start(drone, state_port, Some(state(15)), Some(state(90)));
    let out = Command::new(LINK)
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    let heard = fake.finish();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("battery at 15%") && err.contains("refusing to take off"),
        "{err}"
    );
    assert_eq!(
        heard.first().map(String::as_str),
        Some("command"),
        "{heard:?}"
    );
    assert!(
        !heard.iter().any(|c| c == "takeoff"),
        "took off on the impostor's battery: {heard:?}"
    );
}

#[test]
fn a_take_over_never_takes_off_and_lands_a_drone_that_sends_no_state() {
    let tmp = TempDir::new("link_take_over").unwrap();
    let domain = DomainGuard::new("link_take_over");
    let take_over = |state: Option<String>| {
        let drone = UdpSocket::bind("127.0.0.1:0").unwrap();
        let (config, state_port) = link_mission(tmp.path(), domain.prefix(), &drone, "");
        let fake = FakeDrone::start(drone, state_port, state, None);
        let out = Command::new(LINK)
            .arg("--config")
            .arg(&config)
            .arg("--take-over")
            .output()
            .unwrap();
        let heard = fake.finish();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!heard.iter().any(|c| c == "takeoff"), "took off: {heard:?}");
        (stdout, heard)
    };
    // On the ground (h:0, full battery): left there.
    let (stdout, heard) = take_over(Some(state(100)));
    assert!(stdout.contains("nothing to take over"), "{stdout}");
    assert!(!heard.iter().any(|c| c == "land"), "{heard:?}");
    // No state at all: it may be up, so it is told to land.
    let (stdout, heard) = take_over(None);
    assert!(stdout.contains("sent land"), "{stdout}");
    assert!(heard.iter().any(|c| c == "land"), "{heard:?}");
}

#[test]
fn a_public_drone_address_is_refused_unless_allowed() {
    let tmp = TempDir::new("link_public").unwrap();
    let domain = DomainGuard::new("link_public");
    let config = write_mission(
        tmp.path(),
        domain.prefix(),
        "[clock]\nmode = \"realtime\"\n\n[tello_link]\ndrone = \"8.8.8.8:8889\"\n",
    )
    .unwrap();
    let out = Command::new(LINK)
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("tello_link.drone") && err.contains("allow_public_address"),
        "{err}"
    );
}
