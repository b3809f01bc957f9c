//! The real emulator binary answers a plain `std::net::UdpSocket` client per the SDK.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::net::{SocketAddr, UdpSocket};
use std::process::Command as Process;
use std::time::{Duration, Instant};

use harness::{wait_for_line, ChildGuard};
use tello_protocol::{Reply, TelloState};

const EMULATOR: &str = env!("CARGO_BIN_EXE_tello_emulator");

struct Drone {
    _process: ChildGuard,
    addr: SocketAddr,
    commands: UdpSocket,
    state: UdpSocket,
}

/// Starts an emulator on a free loopback port, with state packets to a socket of ours.
fn drone(extra: &[&str]) -> Drone {
    let state = UdpSocket::bind("127.0.0.1:0").unwrap();
    state
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut cmd = Process::new(EMULATOR);
    cmd.args(["--listen", "127.0.0.1:0", "--state-to"])
        .arg(state.local_addr().unwrap().to_string())
        .args(extra);
    let mut process = ChildGuard::spawn("tello_emulator", &mut cmd).unwrap();
    let mut lines = process.stdout_lines().unwrap();
    let line = wait_for_line(&mut lines, Duration::from_secs(10), |l| {
        l.starts_with("listening on ")
    })
    .expect("emulator did not start");
    let addr: SocketAddr = line.trim_start_matches("listening on ").parse().unwrap();
    let commands = UdpSocket::bind("127.0.0.1:0").unwrap();
    commands
        .set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    Drone {
        _process: process,
        addr,
        commands,
        state,
    }
}

impl Drone {
    fn send(&self, text: &str) {
        self.commands.send_to(text.as_bytes(), self.addr).unwrap();
    }

    fn reply(&self) -> Option<Reply> {
        let mut buf = [0u8; 1024];
        let (n, from) = self.commands.recv_from(&mut buf).ok()?;
        assert_eq!(from, self.addr);
        Some(Reply::parse(&buf[..n]))
    }

    fn ask(&self, text: &str) -> Reply {
        self.send(text);
        self.reply()
            .unwrap_or_else(|| panic!("no reply to {text:?}"))
    }

    /// The next state packet sent from now on (older ones queued in the socket dropped).
    fn fresh_state(&self) -> TelloState {
        self.state.set_nonblocking(true).unwrap();
        let mut buf = [0u8; 1024];
        while self.state.recv(&mut buf).is_ok() {}
        self.state.set_nonblocking(false).unwrap();
        self.state_packet()
    }

    fn state_packet(&self) -> TelloState {
        let mut buf = [0u8; 1024];
        let n = self.state.recv(&mut buf).expect("no state packet");
        TelloState::parse(&buf[..n]).expect("state packet in the documented format")
    }
}

#[test]
fn the_handshake_comes_first_and_commands_get_their_replies() {
    let d = drone(&[]);
    assert!(
        matches!(d.ask("takeoff"), Reply::Error(_)),
        "not in SDK mode yet"
    );
    assert_eq!(d.ask("command"), Reply::Ok);
    let battery = d.ask("battery?").number().unwrap();
    assert!((0.0..=100.0).contains(&battery));
    assert_eq!(d.ask("speed?").number(), Some(100.0));
    assert!(matches!(d.ask("time?"), Reply::Value(v) if v.ends_with('s')));
    assert_eq!(d.ask("height?"), Reply::Value("0dm".into()));
    assert_eq!(d.ask("streamon"), Reply::Ok);
    assert_eq!(d.ask("takeoff"), Reply::Ok);
    assert!(
        matches!(d.ask("takeoff"), Reply::Error(_)),
        "already flying"
    );
    assert_eq!(d.ask("height?"), Reply::Value("12dm".into()));
    assert_eq!(d.ask("land"), Reply::Ok);
}

#[test]
fn rc_gets_no_reply_persists_and_moves_the_drone() {
    let d = drone(&[]);
    assert_eq!(d.ask("command"), Reply::Ok);
    assert_eq!(d.ask("takeoff"), Reply::Ok);
    d.send("rc 0 60 0 0");
    assert_eq!(d.reply(), None, "rc is silent");
    // The next command's reply is its own, not a late one for rc.
    assert!(d.ask("battery?").number().is_some());
    // One rc holds: forward speed builds up over a second without another command.
    std::thread::sleep(Duration::from_millis(1200));
    let vgy = d.fresh_state().vgy_dmps;
    assert!(vgy >= 2, "forward speed {vgy} dm/s");
    d.send("rc 0 0 0 0");
}

#[test]
fn state_packets_arrive_at_about_10_hz_in_the_documented_format() {
    let d = drone(&[]);
    assert_eq!(d.ask("command"), Reply::Ok);
    let _ = d.state_packet();
    let start = Instant::now();
    let mut n = 0;
    while start.elapsed() < Duration::from_secs(2) {
        let s = d.state_packet();
        assert_eq!(s.height_cm, 0, "landed");
        assert_eq!(s.agz_mg, -1000.0);
        n += 1;
    }
    assert!((14..=26).contains(&n), "{n} packets in 2 s");
}

#[test]
fn a_drone_without_commands_lands_by_itself() {
    let d = drone(&["--auto-land-s", "1.0"]);
    assert_eq!(d.ask("command"), Reply::Ok);
    assert_eq!(d.ask("takeoff"), Reply::Ok);
    assert!(d.fresh_state().height_cm > 100);
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(
        d.fresh_state().height_cm,
        0,
        "auto-landed after 1 s of silence"
    );
    assert_eq!(d.ask("height?"), Reply::Value("0dm".into()));
}

#[test]
fn malformed_commands_get_error_replies_and_the_drone_carries_on() {
    let d = drone(&[]);
    assert_eq!(d.ask("command"), Reply::Ok);
    for bad in [
        "fly",
        "rc 1 2 3",
        "rc 1 2 3 x",
        "rc 500 0 0 0",
        "land now",
        "\u{7f}\u{0}",
    ] {
        assert!(matches!(d.ask(bad), Reply::Error(_)), "{bad:?}");
    }
    d.commands.send_to(&[0xff, 0xfe, 0x00], d.addr).unwrap();
    assert!(matches!(d.reply(), Some(Reply::Error(_))));
    d.commands.send_to(&[b'x'; 1500], d.addr).unwrap();
    let _ = d.reply();
    assert!(d.ask("battery?").number().is_some(), "still serving");
}

/// Replies to `n` read commands sent 2 ms apart, read as they come (a burst would
/// overflow the socket's receive buffer and look like loss).
fn replies_to(d: &Drone, n: usize) -> usize {
    let reader = d.commands.try_clone().unwrap();
    reader
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let counter = std::thread::spawn(move || {
        let mut buf = [0u8; 1024];
        let mut got = 0;
        while reader.recv(&mut buf).is_ok() {
            got += 1;
        }
        got
    });
    for _ in 0..n {
        d.send("battery?");
        std::thread::sleep(Duration::from_millis(2));
    }
    counter.join().unwrap()
}

#[test]
fn fault_injection_drops_and_duplicates_at_the_asked_rates() {
    let n = 400;
    // 30 % loss each way: 0.7 × 0.7 = 49 % of the commands are answered.
    let d = drone(&["--loss-pct", "30", "--seed", "3"]);
    let handshake = (0..20).any(|_| {
        d.send("command");
        d.reply() == Some(Reply::Ok)
    });
    assert!(handshake, "no handshake through 30 % loss in 20 tries");
    let got = replies_to(&d, n);
    let rate = got as f64 / n as f64;
    assert!((0.40..0.58).contains(&rate), "answered {rate}");

    // 50 % duplicates: 1.5 replies per command.
    let d = drone(&["--duplicate-pct", "50", "--seed", "3"]);
    assert_eq!(d.ask("command"), Reply::Ok);
    let _ = d.reply(); // a possible duplicate of the handshake reply
    let got = replies_to(&d, n);
    let rate = got as f64 / n as f64;
    assert!((1.40..1.60).contains(&rate), "{rate} replies per command");
}
