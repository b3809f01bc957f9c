//! [`TelloEmulator`]: a Tello on loopback. It speaks the SDK text protocol over real UDP
//! sockets (through [`tello_protocol`], the module the Tello link uses too), flies the
//! simulated drone of [`crate::PayloadDrone`] from the `rc` commands it gets, streams state
//! packets at about 10 Hz, lands by itself after 15 s without a command, and injects faults on
//! request, changeable during a flight: packet loss, delay (both ways), duplicates and
//! reordering, each from a seeded stream, and silence (it hears and obeys but sends nothing).
//! Like a real Tello it flies the last `rc` until the next one, flies the SDK's motion
//! commands (`forward 50`, `cw 90`, `go`, `curve`, `flip`) and replies once they are done
//! ([`crate::tello_maneuver`]), and answers every read command of SDK 2.0.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use tello_protocol::{Command, Query, Reply, TelloState, AUTO_LAND_S, MAX_DATAGRAM, STATE_PORT};

use crate::command_path::CommandPathParams;
use crate::noise::{NoiseStreams, Stream};
use crate::tello_maneuver::{body_to_world, Maneuver, Step, TURN_RATE_DPS};
use crate::world::{SimWorld, SimWorldParams, WorldError};
use shared_types::PayloadObservation;

/// Faults the emulator injects into its UDP traffic.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Percentage of datagrams lost, in each direction.
    pub loss_pct: f64,
    /// Delay added to every datagram, in each direction (a received command acts late).
    pub delay: Duration,
    /// Percentage of sent datagrams that are sent twice.
    pub duplicate_pct: f64,
    /// Percentage of sent datagrams held back so that the next one overtakes them.
    pub reorder_pct: f64,
    /// Sends nothing at all (no reply, no state), while still obeying what it hears: a
    /// drone whose downlink went quiet.
    pub silent: bool,
}

impl Faults {
    /// Checks that the percentages are percentages.
    pub fn validate(&self) -> Result<(), EmulatorError> {
        for (name, value) in [
            ("loss_pct", self.loss_pct),
            ("duplicate_pct", self.duplicate_pct),
            ("reorder_pct", self.reorder_pct),
        ] {
            if !(0.0..=100.0).contains(&value) {
                return Err(EmulatorError::Fault { name, value });
            }
        }
        Ok(())
    }
}

/// How the emulator is set up.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// Address to receive commands on (port 0: any free port).
    pub listen: SocketAddr,
    /// Where state packets go; by default the commanding client's address, port 8890.
    pub state_to: Option<SocketAddr>,
    /// Injected faults.
    pub faults: Faults,
    /// The simulated drone and payload.
    pub world: SimWorldParams,
    /// Seed of the fault and physics noise streams.
    pub seed: u64,
    /// Time without a command after which a flying drone lands.
    pub auto_land: Duration,
    /// Period of state packets.
    pub state_period: Duration,
    /// The battery's charge when the emulator starts (%): it then drains with motor time.
    pub battery_start_pct: f64,
}

impl EmulatorConfig {
    /// Defaults of a real Tello on `listen`.
    pub fn new(listen: SocketAddr) -> Self {
        Self {
            listen,
            state_to: None,
            faults: Faults::default(),
            world: SimWorldParams::default(),
            seed: 1,
            auto_land: Duration::from_secs_f64(AUTO_LAND_S),
            state_period: Duration::from_millis(100),
            battery_start_pct: 100.0,
        }
    }
}

/// Counters of one emulator run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    /// Datagrams received (before loss).
    pub received: u64,
    /// Commands that did not parse (answered with `error`).
    pub malformed: u64,
    /// Datagrams sent (replies and state, duplicates included).
    pub sent: u64,
    /// Datagrams dropped by the loss fault, both directions.
    pub dropped: u64,
    /// Datagrams duplicated.
    pub duplicated: u64,
    /// Datagrams held back for reordering.
    pub reordered: u64,
    /// Automatic landings after command silence.
    pub auto_landings: u64,
    /// `takeoff` commands received (answered `ok` or refused).
    pub takeoffs: u64,
    /// Datagrams not sent because the emulator was silent.
    pub silenced: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flight {
    Landed,
    Flying,
}

/// A datagram waiting for its time: to be sent to `peer`, or handled as received from it.
struct Datagram {
    due: Instant,
    peer: SocketAddr,
    bytes: Vec<u8>,
}

/// The world the emulated drone flies in: the configured one, with the command path's
/// Wi-Fi part left to the emulator's socket (which applies it to the real datagrams).
fn world_params(cfg: &EmulatorConfig) -> SimWorldParams {
    let mut p = cfg.world.clone();
    p.command_path = p.command_path.onboard_part();
    p
}

/// The speed of straight moves until `speed x` sets another, cm/s.
const DEFAULT_SPEED_CMPS: u8 = 100;
/// Flips need at least this charge (a real Tello refuses them below it).
const FLIP_BATTERY_PCT: f64 = 50.0;
/// The emulated drone's serial number (`sn?`).
const SERIAL: &str = "0TQZEMULATOR0001";

/// The emulated drone.
pub struct TelloEmulator {
    cfg: EmulatorConfig,
    socket: UdpSocket,
    world: SimWorld,
    faults_rng: ChaCha8Rng,
    stats: EmulatorStats,
    sdk_mode: bool,
    flight: Flight,
    rc: [i8; 4],
    client: Option<SocketAddr>,
    last_command: Instant,
    last_physics: Instant,
    next_state: Instant,
    outgoing: Vec<Datagram>,
    /// Received datagrams waiting out the delay fault, in arrival order.
    incoming: std::collections::VecDeque<Datagram>,
    motor_time: Duration,
    /// The motion command being flown, and who gets its reply.
    maneuver: Option<(Maneuver, SocketAddr)>,
    /// Heading, degrees clockwise from the world's +y (0 at take-off).
    yaw_deg: f64,
    /// `speed x`: the speed of straight moves.
    speed_cmps: u8,
    /// The world's Wi-Fi command path, applied to the real datagrams received.
    wifi: CommandPathParams,
    wifi_rng: ChaCha8Rng,
}

impl std::fmt::Debug for TelloEmulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TelloEmulator")
            .field("listen", &self.socket.local_addr().ok())
            .field("stats", &self.stats)
            .finish()
    }
}

/// Setting up the emulator failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EmulatorError {
    /// The socket could not be bound or configured.
    #[error("UDP socket on {addr}: {source}")]
    Socket {
        /// The address.
        addr: SocketAddr,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The simulated world is misconfigured.
    #[error(transparent)]
    World(#[from] WorldError),
    /// A fault percentage is outside 0..=100.
    #[error("{name} = {value}: must be a percentage in 0..=100")]
    Fault {
        /// Which fault.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

impl TelloEmulator {
    /// Binds the command socket and builds the simulated drone (landed).
    pub fn bind(cfg: EmulatorConfig) -> Result<Self, EmulatorError> {
        cfg.faults.validate()?;
        let socket_err = |source| EmulatorError::Socket {
            addr: cfg.listen,
            source,
        };
        let socket = UdpSocket::bind(cfg.listen).map_err(socket_err)?;
        socket
            .set_read_timeout(Some(Duration::from_millis(2)))
            .map_err(socket_err)?;
        let world = SimWorld::new(world_params(&cfg), cfg.seed)?;
        let now = Instant::now();
        Ok(Self {
            wifi: cfg.world.command_path.wifi_part(),
            wifi_rng: NoiseStreams::new(cfg.seed).rng(Stream::CommandPath),
            faults_rng: NoiseStreams::new(cfg.seed).rng(Stream::Faults),
            world,
            socket,
            stats: EmulatorStats::default(),
            sdk_mode: false,
            flight: Flight::Landed,
            rc: [0; 4],
            client: None,
            last_command: now,
            last_physics: now,
            next_state: now,
            outgoing: Vec::new(),
            incoming: std::collections::VecDeque::new(),
            motor_time: Duration::ZERO,
            maneuver: None,
            yaw_deg: 0.0,
            speed_cmps: DEFAULT_SPEED_CMPS,
            cfg,
        })
    }

    /// The address commands are received on.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Counters so far.
    pub fn stats(&self) -> EmulatorStats {
        self.stats
    }

    /// Changes the injected faults from now on (datagrams already delayed keep their time).
    pub fn set_faults(&mut self, faults: Faults) -> Result<(), EmulatorError> {
        faults.validate()?;
        self.cfg.faults = faults;
        Ok(())
    }

    /// The faults in force.
    pub fn faults(&self) -> Faults {
        self.cfg.faults
    }

    /// The stick values the drone flies (`rc a b c d`, each -100..=100; zero when landed).
    pub fn rc(&self) -> [i8; 4] {
        self.rc
    }

    /// Serves until `stop` is set; returns the counters.
    pub fn run(&mut self, stop: &AtomicBool) -> EmulatorStats {
        while !stop.load(Ordering::SeqCst) {
            self.poll(|_, _| {});
        }
        self.stats
    }

    /// One round: waits up to 2 ms for a datagram, answers it, then brings the physics up
    /// to now, calling `on_frame` with every camera observation taken on the way and the
    /// payload's position then (the simulator's "link" mode publishes or renders them).
    pub fn poll(&mut self, on_frame: impl FnMut(&PayloadObservation, Option<&Vector3<f64>>)) {
        let mut buf = [0u8; MAX_DATAGRAM];
        match self.socket.recv_from(&mut buf) {
            Ok((n, from)) => self.on_arrival(&buf[..n], from),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            // ICMP port-unreachable from an earlier send surfaces here; not fatal.
            Err(_) => {}
        }
        self.service(Instant::now(), on_frame);
    }

    /// The simulated world (reset at every take-off).
    pub fn world(&self) -> &SimWorld {
        &self.world
    }

    /// Whether the drone is airborne.
    pub fn flying(&self) -> bool {
        self.flight == Flight::Flying
    }

    /// Physics, state packets, auto-land and due datagrams at `now`.
    fn service(
        &mut self,
        now: Instant,
        on_frame: impl FnMut(&PayloadObservation, Option<&Vector3<f64>>),
    ) {
        while let Some(d) = self.incoming.front().filter(|d| d.due <= now) {
            let (bytes, from) = (d.bytes.clone(), d.peer);
            self.incoming.pop_front();
            self.on_datagram(&bytes, from);
        }
        let dt = now.saturating_duration_since(self.last_physics);
        self.last_physics = now;
        if self.flight == Flight::Flying {
            let c = self.flown_command(dt.as_secs_f64(), now);
            self.world.advance_with(c, dt.as_secs_f64(), on_frame);
            self.motor_time += dt;
            if self.maneuver.is_some() {
                // A long move is not command silence.
                self.last_command = now;
            }
            if now.saturating_duration_since(self.last_command) > self.cfg.auto_land {
                self.flight = Flight::Landed;
                self.rc = [0; 4];
                self.stats.auto_landings += 1;
            }
        }
        if self.sdk_mode && now >= self.next_state {
            self.next_state = now + self.cfg.state_period;
            if let Some(to) = self.state_target() {
                let packet = self.state_packet().to_string();
                self.send(packet.into_bytes(), to, now);
            }
        }
        let mut i = 0;
        while i < self.outgoing.len() {
            if self.outgoing[i].due <= now {
                let o = self.outgoing.swap_remove(i);
                if self.socket.send_to(&o.bytes, o.peer).is_ok() {
                    self.stats.sent += 1;
                }
            } else {
                i += 1;
            }
        }
    }

    /// The normalised velocity command flown for the next `dt_s`: the maneuver's, or the
    /// sticks' (turned into the world by the heading); the heading turns meanwhile. A
    /// finished maneuver's reply is queued.
    fn flown_command(&mut self, dt_s: f64, now: Instant) -> Vector3<f64> {
        let scale = self.world.drone().params().command_scale_mps;
        let Some((maneuver, to)) = &mut self.maneuver else {
            let [right, forward, up, yaw] = self.rc.map(|v| f64::from(v) / 100.0);
            self.yaw_deg += yaw * TURN_RATE_DPS * dt_s;
            return body_to_world(Vector3::new(right, forward, up), self.yaw_deg);
        };
        let (s, to) = (self.world.drone().state(), *to);
        let reply = match maneuver.step(s.drone_pos_m, s.drone_vel_mps, dt_s) {
            Step::Fly {
                velocity_mps,
                yaw_rate_dps,
            } => {
                self.yaw_deg += yaw_rate_dps * dt_s;
                return velocity_mps / scale;
            }
            Step::Done => Reply::Ok,
            Step::TimedOut => Reply::Error("the move did not reach its target in time".into()),
        };
        self.maneuver = None;
        self.send(reply.to_string().into_bytes(), to, now);
        Vector3::zeros()
    }

    /// Starts the motion command `cmd` (replied to `from` when done); the refusal's reply.
    fn start_maneuver(&mut self, cmd: Command, from: SocketAddr) -> Option<Reply> {
        if self.flight != Flight::Flying {
            return Some(Reply::Error("not flying".into()));
        }
        if self.maneuver.is_some() {
            return Some(Reply::Error(
                "busy: the last motion command is still being flown".into(),
            ));
        }
        if matches!(cmd, Command::Flip(_)) && self.battery_pct() < FLIP_BATTERY_PCT {
            return Some(Reply::Error("battery too low to flip".into()));
        }
        let pos = self.world.drone().state().drone_pos_m;
        let speed = f64::from(self.speed_cmps) * 0.01;
        match Maneuver::of(cmd, pos, self.yaw_deg, speed)? {
            Ok(m) => {
                self.maneuver = Some((m, from));
                None
            }
            Err(reason) => Some(Reply::Error(reason)),
        }
    }

    fn state_target(&self) -> Option<SocketAddr> {
        self.cfg
            .state_to
            .or_else(|| self.client.map(|c| SocketAddr::new(c.ip(), STATE_PORT)))
    }

    fn percent(&mut self, pct: f64) -> bool {
        // Always draw, so the fault streams stay aligned whatever the percentages are.
        let x: f64 = self.faults_rng.random();
        x * 100.0 < pct
    }

    /// Queues a datagram through the fault pipeline.
    fn send(&mut self, bytes: Vec<u8>, to: SocketAddr, now: Instant) {
        let f = self.cfg.faults;
        let lost = self.percent(f.loss_pct);
        let duplicate = self.percent(f.duplicate_pct);
        let reorder = self.percent(f.reorder_pct);
        if lost {
            self.stats.dropped += 1;
            return;
        }
        if f.silent {
            self.stats.silenced += 1;
            return;
        }
        let mut due = now + f.delay;
        if reorder {
            // Held back long enough for the next datagram (reply or state) to overtake it.
            due += self.cfg.state_period + Duration::from_millis(20);
            self.stats.reordered += 1;
        }
        if duplicate {
            self.stats.duplicated += 1;
            self.outgoing.push(Datagram {
                due,
                peer: to,
                bytes: bytes.clone(),
            });
        }
        self.outgoing.push(Datagram {
            due,
            peer: to,
            bytes,
        });
    }

    /// A datagram off the wire: lost, delayed, or handled at once.
    fn on_arrival(&mut self, datagram: &[u8], from: SocketAddr) {
        self.stats.received += 1;
        if self.percent(self.cfg.faults.loss_pct) {
            self.stats.dropped += 1;
            return;
        }
        let mut delay = self.cfg.faults.delay;
        if !self.wifi.is_ideal() {
            match self.wifi.draw(&mut self.wifi_rng) {
                Some(ns) => delay += Duration::from_nanos(ns),
                None => {
                    self.stats.dropped += 1;
                    return;
                }
            }
        }
        if delay.is_zero() && self.incoming.is_empty() {
            self.on_datagram(datagram, from);
        } else {
            // Behind the ones already waiting: a delay keeps the order.
            self.incoming.push_back(Datagram {
                due: Instant::now() + delay,
                peer: from,
                bytes: datagram.to_vec(),
            });
        }
    }

    fn on_datagram(&mut self, datagram: &[u8], from: SocketAddr) {
        let now = Instant::now();
        self.client = Some(from);
        let reply = match Command::parse(datagram) {
            Err(e) => {
                self.stats.malformed += 1;
                Some(Reply::Error(e.to_string()))
            }
            Ok(cmd) => {
                if self.sdk_mode {
                    self.last_command = now;
                }
                self.execute(cmd, from)
            }
        };
        if let Some(reply) = reply {
            self.send(reply.to_string().into_bytes(), from, now);
        }
    }

    fn execute(&mut self, cmd: Command, from: SocketAddr) -> Option<Reply> {
        if !self.sdk_mode && cmd != Command::Sdk {
            return Some(Reply::Error("not in SDK mode: send 'command' first".into()));
        }
        let ok = Some(Reply::Ok);
        self.stats.takeoffs += u64::from(cmd == Command::Takeoff);
        match cmd {
            Command::Sdk => {
                self.sdk_mode = true;
                ok
            }
            Command::Takeoff => self.take_off(),
            Command::Land | Command::Emergency => {
                self.flight = Flight::Landed;
                self.rc = [0; 4];
                self.maneuver = None;
                ok
            }
            Command::StreamOn | Command::StreamOff => ok,
            Command::Rc {
                right,
                forward,
                up,
                yaw,
            } => {
                // The sticks take over from a motion command (its reply never comes).
                self.maneuver = None;
                self.rc = [right, forward, up, yaw];
                None
            }
            Command::Stop => {
                self.maneuver = None;
                self.rc = [0; 4];
                ok
            }
            Command::SetSpeed(v) => {
                self.speed_cmps = v;
                ok
            }
            Command::Read(q) => Some(Reply::Value(self.answer(q))),
            Command::Move { .. }
            | Command::Rotate { .. }
            | Command::Flip(_)
            | Command::Go { .. }
            | Command::Curve { .. } => self.start_maneuver(cmd, from),
        }
    }

    fn take_off(&mut self) -> Option<Reply> {
        match self.flight {
            Flight::Flying => Some(Reply::Error("already flying".into())),
            Flight::Landed if self.battery_pct() < 10.0 => {
                Some(Reply::Error("battery too low to take off".into()))
            }
            Flight::Landed => {
                // Take-off is immediate: the drone hovers at the start height.
                match SimWorld::new(world_params(&self.cfg), self.cfg.seed) {
                    Ok(w) => {
                        self.world = w;
                        self.flight = Flight::Flying;
                        self.rc = [0; 4];
                        self.yaw_deg = 0.0;
                        Some(Reply::Ok)
                    }
                    Err(e) => Some(Reply::Error(e.to_string())),
                }
            }
        }
    }

    /// A read command's value, in the form a real Tello gives it.
    fn answer(&self, q: Query) -> String {
        let s = self.state_packet();
        match q {
            Query::Battery => format!("{}", self.battery_pct().round() as i32),
            Query::Speed => format!("{:.1}", f64::from(self.speed_cmps)),
            Query::Time => format!("{}s", self.motor_time.as_secs()),
            Query::Height => format!("{}dm", (self.height_m() * 10.0).round() as i32),
            Query::Temperature => format!("{}~{}C", s.temp_low_c, s.temp_high_c),
            Query::Attitude => format!(
                "pitch:{};roll:{};yaw:{};",
                s.pitch_deg, s.roll_deg, s.yaw_deg
            ),
            Query::Barometer => format!("{:.2}", s.baro_m),
            Query::Acceleration => format!(
                "agx:{:.2};agy:{:.2};agz:{:.2};",
                s.agx_mg, s.agy_mg, s.agz_mg
            ),
            Query::Tof => format!("{}mm", s.tof_cm * 10),
            Query::WifiSnr => "90".to_owned(),
            Query::SdkVersion => "20".to_owned(),
            Query::Serial => SERIAL.to_owned(),
        }
    }

    fn battery_pct(&self) -> f64 {
        // About 12 minutes of motor time on a full battery.
        (self.cfg.battery_start_pct - self.motor_time.as_secs_f64() / 7.2).clamp(0.0, 100.0)
    }

    fn height_m(&self) -> f64 {
        match self.flight {
            Flight::Flying => self.world.drone().state().drone_pos_m.z,
            Flight::Landed => 0.0,
        }
    }

    fn state_packet(&self) -> TelloState {
        let t = self.world.telemetry(0);
        let flying = self.flight == Flight::Flying;
        let dm = |v: f32| if flying { (v * 10.0).round() as i32 } else { 0 };
        let h_cm = (self.height_m() * 100.0).round() as i32;
        let g_mg = 1000.0 / crate::G_MPS2 as f32;
        TelloState {
            pitch_deg: if flying {
                t.pitch_deg.round() as i32
            } else {
                0
            },
            roll_deg: if flying { t.roll_deg.round() as i32 } else { 0 },
            // −180..180, as the Tello reports it.
            yaw_deg: ((self.yaw_deg + 180.0).rem_euclid(360.0) - 180.0).round() as i32,
            vgx_dmps: dm(t.vx_mps),
            vgy_dmps: dm(t.vy_mps),
            vgz_dmps: dm(t.vz_mps),
            temp_low_c: 43,
            temp_high_c: 46,
            tof_cm: h_cm + 10,
            height_cm: h_cm,
            battery_pct: self.battery_pct().round() as i32,
            baro_m: 150.0 + self.height_m() as f32,
            time_s: self.motor_time.as_secs() as i32,
            agx_mg: if flying { t.ax_mps2 * g_mg } else { 0.0 },
            agy_mg: if flying { t.ay_mps2 * g_mg } else { 0.0 },
            agz_mg: if flying {
                -1000.0 - t.az_mps2 * g_mg
            } else {
                -1000.0
            },
        }
    }
}
