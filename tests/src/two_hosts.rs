//! Two hosts on one machine, for a run split across them: a network namespace each (the
//! drone side's and the base station's) joined by a veth pair, the base station's clocks
//! offset by a time namespace, and the link between them cut or slowed on demand.
//!
//! This kernel has no `netem` qdisc (`tc qdisc add ... netem` answers "Specified qdisc kind
//! is unknown"), so the delay is a relay in the drone side's namespace: the base station's
//! tunnel connects to it, and it forwards each direction's bytes to the drone side's tunnel
//! `delay` later (a run that slows the network goes through it from the start; one that
//! does not goes straight over the veth). The cut is the veth itself going down.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::fd::AsRawFd;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::HarnessError;

/// The drone side's address on the veth.
pub const DRONE_ADDR: &str = "10.77.0.1";
/// The base station's.
pub const BASE_ADDR: &str = "10.77.0.2";
/// Where the drone side's tunnel listens (in its namespace).
pub const TUNNEL_PORT: u16 = 7447;
/// Where the relay listens for the base station (in the drone side's namespace).
pub const RELAY_PORT: u16 = 7448;

fn ip(args: &[&str]) -> Result<(), HarnessError> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| HarnessError(format!("ip {}: {e} (iproute2 is needed)", args.join(" "))))?;
    if out.status.success() {
        return Ok(());
    }
    Err(HarnessError(format!(
        "ip {}: {} (network namespaces need root)",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    )))
}

/// The two namespaces and the veth between them, removed on drop.
#[derive(Debug)]
pub struct TwoHosts {
    drone_ns: String,
    base_ns: String,
    drone_if: String,
    delay_us: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
}

impl TwoHosts {
    /// Creates them (names from this process's id, so parallel tests never meet).
    pub fn create() -> Result<Self, HarnessError> {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = format!(
            "{}{}",
            std::process::id() % 100_000,
            N.fetch_add(1, Ordering::SeqCst)
        );
        let (drone_ns, base_ns) = (format!("lfd{n}"), format!("lfb{n}"));
        let (drone_if, base_if) = (format!("lfd{n}v"), format!("lfb{n}v"));
        ip(&["netns", "add", &drone_ns])?;
        let hosts = Self {
            drone_ns,
            base_ns,
            drone_if,
            delay_us: Arc::new(AtomicU64::new(0)),
            stop: Arc::new(AtomicBool::new(false)),
        };
        ip(&["netns", "add", &hosts.base_ns])?;
        ip(&[
            "link",
            "add",
            &hosts.drone_if,
            "netns",
            &hosts.drone_ns,
            "type",
            "veth",
            "peer",
            "name",
            &base_if,
            "netns",
            &hosts.base_ns,
        ])?;
        for (ns, dev, addr) in [
            (&hosts.drone_ns, &hosts.drone_if, DRONE_ADDR),
            (&hosts.base_ns, &base_if, BASE_ADDR),
        ] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/30"), "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(hosts)
    }

    /// `program` on the drone side.
    pub fn drone(&self, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.drone_ns]).arg(program);
        c
    }

    /// `program` on the base station, whose CLOCK_MONOTONIC (and BOOTTIME) run
    /// `clock_offset_s` ahead of the drone side's.
    pub fn base(&self, program: &Path, clock_offset_s: u32) -> Command {
        let offset = clock_offset_s.to_string();
        let mut c = Command::new("ip");
        c.args([
            "netns",
            "exec",
            &self.base_ns,
            "unshare",
            "--time",
            "--fork",
        ])
        .args(["--monotonic", &offset, "--boottime", &offset])
        .arg(program);
        c
    }

    /// Takes the veth down (`true`) or up again.
    pub fn cut(&self, down: bool) -> Result<(), HarnessError> {
        let state = if down { "down" } else { "up" };
        ip(&["-n", &self.drone_ns, "link", "set", &self.drone_if, state])
    }

    /// From now on the relay holds each direction's bytes this long.
    pub fn delay(&self, delay: Duration) {
        self.delay_us
            .store(delay.as_micros() as u64, Ordering::Relaxed);
    }

    /// Starts the relay: in the drone side's namespace, from [`RELAY_PORT`] (where the base
    /// station connects) to its tunnel on [`TUNNEL_PORT`].
    pub fn start_relay(&self) -> Result<(), HarnessError> {
        let ns = std::fs::File::open(format!("/var/run/netns/{}", self.drone_ns))
            .map_err(|e| HarnessError(format!("opening the drone side's namespace: {e}")))?;
        let (delay, stop) = (self.delay_us.clone(), self.stop.clone());
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            // SAFETY: setns(2) on an open namespace file; it moves this thread alone.
            let entered = unsafe { libc::setns(ns.as_raw_fd(), libc::CLONE_NEWNET) } == 0;
            let listener = entered
                .then(|| TcpListener::bind((DRONE_ADDR, RELAY_PORT)).ok())
                .flatten();
            let _ = ready_tx.send(listener.is_some());
            if let Some(l) = listener {
                relay_accept(&l, &delay, &stop);
            }
        });
        match ready_rx.recv_timeout(Duration::from_secs(5)) {
            Ok(true) => Ok(()),
            _ => Err(HarnessError(
                "the relay could not listen in the drone side's namespace".into(),
            )),
        }
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // The veth goes with its namespaces.
        let _ = ip(&["netns", "del", &self.drone_ns]);
        let _ = ip(&["netns", "del", &self.base_ns]);
    }
}

fn relay_accept(listener: &TcpListener, delay: &Arc<AtomicU64>, stop: &Arc<AtomicBool>) {
    let _ = listener.set_nonblocking(true);
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((base, _)) => {
                let to: SocketAddr = (std::net::Ipv4Addr::new(10, 77, 0, 1), TUNNEL_PORT).into();
                if let Ok(drone) = TcpStream::connect(to) {
                    let _ = base.set_nonblocking(false);
                    // Nagle's wait for an ack (the peer delays it up to 40 ms) is no delay
                    // asked for: every chunk is written when it is due.
                    let _ = base.set_nodelay(true);
                    let _ = drone.set_nodelay(true);
                    for (from, into) in [(&base, &drone), (&drone, &base)] {
                        if let (Ok(f), Ok(i)) = (from.try_clone(), into.try_clone()) {
                            let (d, s) = (delay.clone(), stop.clone());
                            std::thread::spawn(move || forward(f, i, &d, &s));
                        }
                    }
                }
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Copies `from` into `into`, each chunk `delay` after it was read, in order.
fn forward(mut from: TcpStream, into: TcpStream, delay: &Arc<AtomicU64>, stop: &Arc<AtomicBool>) {
    let (tx, rx) = std::sync::mpsc::channel::<(Instant, Vec<u8>)>();
    let writer_stop = stop.clone();
    std::thread::spawn(move || {
        let mut into = into;
        for (due, bytes) in rx {
            if writer_stop.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            if into.write_all(&bytes).is_err() {
                return;
            }
        }
        let _ = into.shutdown(std::net::Shutdown::Write);
    });
    let mut buf = vec![0u8; 64 * 1024];
    while let Ok(n) = from.read(&mut buf) {
        if n == 0 || stop.load(Ordering::Relaxed) {
            return;
        }
        let due = Instant::now() + Duration::from_micros(delay.load(Ordering::Relaxed));
        if tx.send((due, buf[..n].to_vec())).is_err() {
            return;
        }
    }
}
