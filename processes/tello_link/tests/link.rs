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

#[test]
fn state_from_another_address_is_ignored_and_a_low_battery_refuses_take_off() {
    let tmp = TempDir::new("link_battery").unwrap();
    let domain = DomainGuard::new("link_battery");
    let drone = UdpSocket::bind("127.0.0.1:0").unwrap();
    drone
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let state_port = {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let config = write_mission(
        tmp.path(),
        domain.prefix(),
        &format!(
            "[clock]\nmode = \"realtime\"\n\n[tello_link]\ndrone = \"{}\"\ncommand_bind = \
             \"127.0.0.1:0\"\nstate_bind = \"127.0.0.1:{state_port}\"\nmin_battery_pct = 30.0\n",
            drone.local_addr().unwrap()
        ),
    )
    .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let heard = Arc::new(Mutex::new(Vec::<String>::new()));
    // The drone answers `ok` and streams state with 15 % battery; an impostor on another
    // loopback address streams 90 %.
    let fake = {
        let (stop, heard) = (stop.clone(), heard.clone());
        std::thread::spawn(move || {
            let impostor = UdpSocket::bind("127.0.0.2:0").unwrap();
            let mut buf = [0u8; 256];
            while !stop.load(Ordering::SeqCst) {
                let _ = impostor.send_to(state(90).as_bytes(), ("127.0.0.1", state_port));
                let _ = drone.send_to(state(15).as_bytes(), ("127.0.0.1", state_port));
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
    let out = Command::new(LINK)
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    stop.store(true, Ordering::SeqCst);
    fake.join().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("battery at 15%") && err.contains("refusing to take off"),
        "{err}"
    );
    let heard = heard.lock().unwrap();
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
