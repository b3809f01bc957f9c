//! The real `teleop` binary driven by scripted keys on its stdin (a pipe: no raw mode): its
//! commands on the bus are the keys' (source manual), they drop to zero 0.5 s after the last
//! key (the dead-man rule), space stops at once, and `q` ends it cleanly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use harness::{bin, DomainGuard, TempDir};
use shared_types::topics::VELOCITY_COMMAND;
use shared_types::{CommandSource, VelocityCommand};

/// Every command received until `until`, with when it came.
fn collect(
    sub: &runtime::Subscriber<VelocityCommand>,
    until: Instant,
    into: &mut Vec<(Instant, VelocityCommand)>,
) {
    while Instant::now() < until {
        sub.drain(|c| into.push((Instant::now(), c))).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A teleop process on a prefix of its own: keys on its stdin, its commands subscribed.
struct Teleop {
    bus_cfg: runtime::BusConfig,
    prefix: String,
    sub: runtime::Subscriber<VelocityCommand>,
    _bus: runtime::Bus,
    child: std::process::Child,
    keys: std::process::ChildStdin,
}

impl Teleop {
    /// Starts it on a mission with a real-time clock and `teleop` (its `[teleop]` sections).
    fn start(dir: &std::path::Path, domain: &DomainGuard, teleop: &str) -> Self {
        let mission = harness::write_mission(
            dir,
            domain.prefix(),
            &format!("[clock]\nmode = \"realtime\"\nperiod_s = 0.25\n\n{teleop}"),
        )
        .unwrap();
        let bus_cfg = runtime::config::MissionFile::load(&mission)
            .unwrap()
            .bus()
            .unwrap();
        let bus = runtime::Bus::open(&bus_cfg, "test").unwrap();
        let sub = bus.subscriber(VELOCITY_COMMAND, 64).unwrap();
        let mut child = Command::new(bin("teleop"))
            .arg("--config")
            .arg(&mission)
            .stdin(Stdio::piped())
            .spawn()
            .unwrap();
        let keys = child.stdin.take().unwrap();
        Self {
            bus_cfg,
            prefix: domain.prefix().to_owned(),
            sub,
            _bus: bus,
            child,
            keys,
        }
    }

    /// `q`: a clean exit within 5 s; then the domain closes and nothing is left.
    fn quit(mut self) {
        self.keys.write_all(b"q").unwrap();
        let start = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            assert!(
                start.elapsed() < Duration::from_secs(5),
                "teleop did not quit on q"
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(status.success(), "{status}");
        let (bus_cfg, prefix) = (self.bus_cfg.clone(), self.prefix.clone());
        drop(self);
        // The last one out closes the domain (a run's logger does it), and nothing is left.
        runtime::close_domain(&bus_cfg).unwrap();
        assert!(harness::wait_for_no_leftovers(&prefix, Duration::from_secs(3)).is_empty());
    }
}

#[test]
fn scripted_keys_fly_their_axes_and_silence_stops_the_drone_within_the_dead_man_time() {
    let tmp = TempDir::new("teleop").unwrap();
    let domain = DomainGuard::new("teleop");
    let mut t = Teleop::start(
        tmp.path(),
        &domain,
        "[teleop]\nspeed = 0.4\ndead_man_s = 0.5\n",
    );
    let (sub, keys) = (&t.sub, &mut t.keys);
    let mut got = Vec::new();
    // Up and running: commands come, all zero.
    collect(sub, Instant::now() + Duration::from_secs(3), &mut got);
    assert!(!got.is_empty(), "no command from teleop");
    assert!(got.iter().all(|(_, c)| [c.vx, c.vy, c.vz] == [0.0; 3]));

    // `d` held (repeating every 50 ms) for 1.5 s, then ↑ for 1.5 s: right, then forward.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1500) {
        keys.write_all(b"d").unwrap();
        collect(sub, Instant::now() + Duration::from_millis(50), &mut got);
    }
    let last_d = Instant::now();
    while last_d.elapsed() < Duration::from_millis(1500) {
        keys.write_all(b"\x1b[A").unwrap(); // ↑: forward
        collect(sub, Instant::now() + Duration::from_millis(50), &mut got);
    }
    let last_key = Instant::now();
    collect(sub, Instant::now() + Duration::from_millis(1500), &mut got);

    let flown: Vec<(f64, [f32; 3])> = got
        .iter()
        .filter(|(at, _)| *at >= t0)
        .map(|(at, c)| {
            assert_eq!(c.source(), Some(CommandSource::Manual));
            (at.duration_since(t0).as_secs_f64(), [c.vx, c.vy, c.vz])
        })
        .collect();
    let d_s = last_d.duration_since(t0).as_secs_f64();
    let key_s = last_key.duration_since(t0).as_secs_f64();
    // While `d` repeats (after its first tick), right at 0.4.
    assert!(
        flown
            .iter()
            .filter(|(t, _)| (0.3..d_s).contains(t))
            .all(|(_, c)| *c == [0.4, 0.0, 0.0]),
        "{flown:?}"
    );
    // Forward while ↑ repeats; right dropped within the dead-man time (plus a tick).
    assert!(
        flown
            .iter()
            .filter(|(t, _)| (d_s + 0.8..key_s).contains(t))
            .all(|(_, c)| *c == [0.0, 0.4, 0.0]),
        "{flown:?}"
    );
    // Silence: every axis zero 0.5 s after the last key, plus a tick (0.25 s) and up to
    // 0.25 s of scheduling on a loaded machine (the unit test checks the 0.5 s exactly).
    let after: Vec<_> = flown.iter().filter(|(t, _)| *t > key_s + 1.0).collect();
    assert!(after.len() >= 2, "{flown:?}");
    assert!(after.iter().all(|(_, c)| *c == [0.0; 3]), "{flown:?}");
    let moving_until = flown
        .iter()
        .filter(|(_, c)| *c != [0.0; 3])
        .map(|(t, _)| *t)
        .fold(0.0, f64::max);
    assert!(
        moving_until <= key_s + 1.0,
        "a command moved {:.2} s after the last key",
        moving_until - key_s
    );

    // Space stops at once; q quits cleanly.
    space_stops(&mut t);
    t.quit();
}

/// `r`, then space: zero within a tick (and scheduling).
fn space_stops(t: &mut Teleop) {
    let mut got = Vec::new();
    t.keys.write_all(b"r").unwrap();
    collect(
        &t.sub,
        Instant::now() + Duration::from_millis(300),
        &mut got,
    );
    t.keys.write_all(b" ").unwrap();
    let space = Instant::now();
    let mut rest = Vec::new();
    collect(
        &t.sub,
        Instant::now() + Duration::from_millis(600),
        &mut rest,
    );
    assert!(
        rest.iter()
            .filter(|(at, _)| at.duration_since(space) > Duration::from_millis(300))
            .all(|(_, c)| [c.vx, c.vy, c.vz] == [0.0; 3]),
        "{rest:?}"
    );
}

/// The newest command at least `after` from now.
fn newest_after(sub: &runtime::Subscriber<VelocityCommand>, after: Duration) -> [f32; 3] {
    let mut got = Vec::new();
    collect(sub, Instant::now() + after, &mut got);
    let c = got.last().expect("no command").1;
    [c.vx, c.vy, c.vz]
}

#[test]
fn a_gamepad_commands_only_while_its_enable_button_is_held_and_not_once_unplugged() {
    use teleop::gamepad::JsEvent;
    let tmp = TempDir::new("teleop_pad").unwrap();
    let domain = DomainGuard::new("teleop_pad");
    // The device: a FIFO the test writes joystick events into, as the kernel would.
    let fifo = tmp.path().join("js0");
    let c_path = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    let t = Teleop::start(
        tmp.path(),
        &domain,
        &format!(
            "[teleop]\nspeed = 0.4\n\n[teleop.gamepad]\ndevice = {:?}\n",
            fifo.display().to_string()
        ),
    );
    let sub = &t.sub;
    // Opens once teleop has it open for reading.
    let mut pad = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
    let send = |pad: &mut std::fs::File, kind: u8, number: u8, value: i16| {
        pad.write_all(
            &JsEvent {
                value,
                kind,
                number,
            }
            .to_bytes(0),
        )
        .unwrap();
    };
    send(&mut pad, 0x82, 0, 0);
    send(&mut pad, 0x02, 0, 32767); // right, full travel
    assert_eq!(
        newest_after(sub, Duration::from_millis(800)),
        [0.0; 3],
        "not enabled"
    );
    send(&mut pad, 0x01, 4, 1); // the enable button
    assert_eq!(
        newest_after(sub, Duration::from_millis(800)),
        [0.4, 0.0, 0.0]
    );
    send(&mut pad, 0x01, 4, 0);
    assert_eq!(
        newest_after(sub, Duration::from_millis(800)),
        [0.0; 3],
        "released"
    );
    send(&mut pad, 0x01, 4, 1);
    assert_eq!(
        newest_after(sub, Duration::from_millis(800)),
        [0.4, 0.0, 0.0]
    );
    drop(pad); // unplugged
    assert_eq!(
        newest_after(sub, Duration::from_millis(800)),
        [0.0; 3],
        "unplugged"
    );
    t.quit();
}
