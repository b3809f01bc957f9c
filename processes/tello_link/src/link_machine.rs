//! [`LinkMachine`]: the link's protocol as a state machine — handshake → battery → taking off
//! → flying → landing → landed — with a pure [`LinkMachine::step`]: an input (the loop's
//! turn, something the client saw, shutdown) and the time in, actions out. No sockets, no
//! clock: the UDP shell (`run.rs`) carries the actions out, and tests script the inputs.

use std::time::{Duration, Instant};

use shared_types::{FlightState, LinkState, ProcessState};
use tello_protocol::{Command, Event, Query, Reply, TelloState};

use crate::config::LinkConfig;

/// `rc 0 0 0 0`: hover.
pub const HOVER: Command = Command::Rc {
    right: 0,
    forward: 0,
    up: 0,
    yaw: 0,
};
/// No state packet for this long: the link is lost.
pub const STATE_SILENCE: Duration = Duration::from_secs(1);
/// Height above the take-off point at which the state stream says the drone is airborne.
pub const AIRBORNE_CM: i32 = 20;
/// How long after the handshake the battery is awaited from the state stream before it is
/// asked for (the stream runs at 10 Hz once in SDK mode).
pub const FIRST_STATE_WAIT: Duration = Duration::from_secs(2);
/// Tries of `takeoff`, each re-sent only while the state says the drone is on the ground.
pub const TAKEOFF_TRIES: u32 = 3;
/// Tries of the final `land`, and the wait for each answer: the link exits within 2 s of a
/// shutdown even over a lossy link.
pub const LAND_TRIES: u32 = 3;
/// The wait for each answer to the final `land`.
pub const LAND_REPLY_WAIT: Duration = Duration::from_millis(250);

/// How the link starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// As the mission says: take off (`takeoff`), or take over a drone already airborne.
    Mission,
    /// After a crash of the link: take over an airborne drone, never take off.
    TakeOver,
}

/// What the machine is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input<'a> {
    /// The loop's turn: the velocity the command stream asks for now (`None`: none valid),
    /// and whether the client may send a command now (none in flight, no quiet time).
    Tick {
        /// The valid command's velocity (normalised).
        velocity: Option<[f32; 3]>,
        /// The client is ready for a command.
        ready: bool,
    },
    /// What the client saw.
    Client(&'a Event),
    /// Shutdown was requested: land if flying, then exit.
    Shutdown,
}

/// What the shell is to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Send a command whose reply is awaited for `timeout` (it comes as an [`Event`]).
    Send {
        /// The command.
        command: Command,
        /// The reply timeout.
        timeout: Duration,
    },
    /// Re-send a command at once, past the client's quiet time (a retry of a command that
    /// means the same whichever attempt a reply answers: `command`, `land`, reads).
    Retry {
        /// The command.
        command: Command,
        /// The reply timeout.
        timeout: Duration,
    },
    /// Send a command whose reply is neither awaited nor matched (a redundant `land`).
    SendUnmatched(Command),
    /// Send `rc`.
    Rc(Command),
    /// Forget the command in flight (landing comes first).
    Abandon,
    /// Publish the telemetry of this state packet, with the link's and the flight's state.
    Telemetry(TelloState, LinkState, FlightState),
    /// Print a line for the operator (stdout).
    Say(String),
    /// The link is done: exit, successfully or with the error.
    Exit(Result<(), String>),
}

/// Where the protocol is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Before the first turn.
    Begin,
    /// `command` sent; `tries` so far.
    Handshake { tries: u32 },
    /// In SDK mode, awaiting the first state packet (then the battery by asking).
    Battery { since: Instant, asked: u32 },
    /// On the ground, ready, until the pilot's first command (`wait_for_pilot`).
    AwaitPilot,
    /// `takeoff` sent `tries` times.
    TakingOff { tries: u32 },
    /// Commanding `rc`.
    Flying,
    /// Landing in flight (command silence, low battery): `land` until it is answered.
    Landing,
    /// On the ground, streaming telemetry (landed, or `takeoff = false`).
    Ground,
    /// Shutdown: the final `land`, tried `tries` times.
    FinalLanding { tries: u32 },
    /// Exited.
    Done,
}

/// What the link did, printed at the end.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Times the command stream stopped and the drone was made to hover.
    pub hovers: u64,
    /// Why the drone landed, if it did.
    pub landed: Option<&'static str>,
}

/// The link's protocol.
#[derive(Debug, Clone)]
pub struct LinkMachine {
    cfg: LinkConfig,
    start: Start,
    phase: Phase,
    flight: FlightState,
    link: LinkState,
    /// The command sent whose answer (or timeout) is awaited.
    awaiting: Option<Command>,
    battery_pct: Option<f64>,
    /// The first state packet (decides airborne or not).
    first_state: Option<TelloState>,
    height_cm: i32,
    last_state: Option<Instant>,
    last_active: Option<Instant>,
    last_rc: Option<Command>,
    next_rc: Option<Instant>,
    next_status: Option<Instant>,
    hovering: bool,
    counters: Counters,
}

impl LinkMachine {
    /// A machine for `cfg`, starting as `start` says.
    pub fn new(cfg: LinkConfig, start: Start) -> Self {
        Self {
            cfg,
            start,
            phase: Phase::Begin,
            flight: FlightState::Landed,
            link: LinkState::Connected,
            awaiting: None,
            battery_pct: None,
            first_state: None,
            height_cm: 0,
            last_state: None,
            last_active: None,
            last_rc: None,
            next_rc: None,
            next_status: None,
            hovering: true,
            counters: Counters::default(),
        }
    }

    /// Whether it waits on the ground for the pilot's first command (the shell passes the
    /// command stream's velocity then too).
    pub fn awaits_pilot(&self) -> bool {
        self.phase == Phase::AwaitPilot
    }

    /// The flight's state.
    pub fn flight(&self) -> FlightState {
        self.flight
    }

    /// The counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Whether it has exited.
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// The state its health reports give.
    pub fn health(&self) -> ProcessState {
        match (self.phase, self.flight, self.link) {
            // Starting until airborne (a take-off is not watched as a hang).
            (
                Phase::Begin
                | Phase::Handshake { .. }
                | Phase::Battery { .. }
                | Phase::TakingOff { .. },
                _,
                _,
            ) => ProcessState::Starting,
            (_, _, LinkState::Lost) | (_, FlightState::Landing | FlightState::Landed, _) => {
                ProcessState::Degraded
            }
            _ if self.counters.hovers > 0 => ProcessState::Degraded,
            _ => ProcessState::Running,
        }
    }

    /// Takes `input` at `now`; appends what to do to `actions`.
    pub fn step(&mut self, now: Instant, input: Input<'_>, actions: &mut Vec<Action>) {
        match input {
            Input::Shutdown => self.shutdown(actions),
            Input::Client(Event::State(s)) => self.on_state(now, s, actions),
            Input::Client(Event::Answered { command, reply }) => {
                self.awaiting = None;
                self.on_answer(now, *command, reply, actions);
            }
            Input::Client(Event::TimedOut { command }) => {
                self.awaiting = None;
                self.on_timeout(*command, actions);
            }
            Input::Tick { velocity, ready } => {
                // One command in flight at a time, also within one turn.
                let ready = ready && self.awaiting.is_none();
                self.on_tick(now, velocity, ready, actions);
            }
        }
    }

    fn send(&mut self, command: Command, timeout: Duration, actions: &mut Vec<Action>) {
        self.awaiting = Some(command);
        actions.push(Action::Send { command, timeout });
    }

    fn retry(&mut self, command: Command, timeout: Duration, actions: &mut Vec<Action>) {
        self.awaiting = Some(command);
        actions.push(Action::Retry { command, timeout });
    }

    fn exit(&mut self, result: Result<(), String>, actions: &mut Vec<Action>) {
        self.phase = Phase::Done;
        actions.push(Action::Exit(result));
    }

    fn reply_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.cfg.reply_timeout_s)
    }

    fn on_tick(
        &mut self,
        now: Instant,
        velocity: Option<[f32; 3]>,
        ready: bool,
        actions: &mut Vec<Action>,
    ) {
        match self.phase {
            Phase::Begin => {
                if self.start == Start::TakeOver {
                    // Restarted after a crash: the drone still flies the dead link's last
                    // sticks. Centre them first; on the ground rc does nothing.
                    actions.push(Action::Rc(HOVER));
                }
                self.phase = Phase::Handshake { tries: 0 };
                self.on_tick(now, velocity, ready, actions);
                return;
            }
            Phase::Handshake { tries: 0 } if ready => {
                self.phase = Phase::Handshake { tries: 1 };
                self.send(Command::Sdk, self.reply_timeout(), actions);
            }
            Phase::Battery { since, asked } => {
                if asked == 0 && now.duration_since(since) >= FIRST_STATE_WAIT && ready {
                    self.phase = Phase::Battery { since, asked: 1 };
                    let read = Command::Read(Query::Battery);
                    self.send(read, self.reply_timeout(), actions);
                }
            }
            Phase::AwaitPilot if velocity.is_some() => {
                tracing::info!("the pilot's first command: taking off");
                self.phase = Phase::TakingOff { tries: 0 };
                self.on_tick(now, None, ready, actions);
                return;
            }
            Phase::TakingOff { tries } => {
                if ready {
                    self.phase = Phase::TakingOff { tries: tries + 1 };
                    let timeout = Duration::from_secs_f64(self.cfg.takeoff_timeout_s);
                    self.send(Command::Takeoff, timeout, actions);
                }
            }
            Phase::Flying => self.fly(now, velocity, ready, actions),
            Phase::Landing => {
                if ready {
                    self.send(Command::Land, self.reply_timeout(), actions);
                }
            }
            Phase::Handshake { .. }
            | Phase::AwaitPilot
            | Phase::Ground
            | Phase::FinalLanding { .. }
            | Phase::Done => {}
        }
        self.watch_state(now);
    }

    /// The link is lost after [`STATE_SILENCE`] without a state packet (once it is up).
    fn watch_state(&mut self, now: Instant) {
        let Some(last) = self.last_state else {
            return;
        };
        if now.duration_since(last) > STATE_SILENCE && self.link != LinkState::Lost {
            self.link = LinkState::Lost;
            tracing::warn!("no state packet for {STATE_SILENCE:?}");
        }
    }

    /// Flying: the command's velocity as `rc` (hover once it lapses), re-sent every
    /// `rc_period_s`; land after `land_after_s` without one; ask the battery now and then.
    fn fly(
        &mut self,
        now: Instant,
        velocity: Option<[f32; 3]>,
        ready: bool,
        actions: &mut Vec<Action>,
    ) {
        if velocity.is_some() {
            self.last_active = Some(now);
            self.hovering = false;
        } else if !self.hovering {
            self.hovering = true;
            self.counters.hovers += 1;
            tracing::warn!("command deadline passed: hover");
        }
        let land_after = Duration::from_secs_f64(self.cfg.land_after_s);
        if self
            .last_active
            .is_some_and(|t| now.duration_since(t) > land_after)
        {
            tracing::warn!("no command for {} s: landing", self.cfg.land_after_s);
            self.land_in_flight("command silence", actions);
            return;
        }
        let s = self.cfg.rc_scale;
        let rc = velocity.map_or(HOVER, |v| {
            Command::rc_from_normalised(v[0] * s[0], v[1] * s[1], v[2] * s[2], 0.0)
        });
        if self.last_rc != Some(rc) || self.next_rc.is_none_or(|t| now >= t) {
            actions.push(Action::Rc(rc));
            self.last_rc = Some(rc);
            self.next_rc = Some(now + Duration::from_secs_f64(self.cfg.rc_period_s));
        }
        if ready && self.next_status.is_some_and(|t| now >= t) {
            self.send(Command::Read(Query::Battery), self.reply_timeout(), actions);
            self.next_status = Some(now + Duration::from_secs_f64(self.cfg.status_period_s));
        }
    }

    /// Flying from now on (taken off, or taken over).
    fn airborne(&mut self, now: Instant) {
        self.phase = Phase::Flying;
        self.flight = FlightState::Flying;
        self.last_active = Some(now);
        self.last_state.get_or_insert(now);
        self.next_status = Some(now + Duration::from_secs_f64(self.cfg.status_period_s));
        tracing::info!(drone = %self.cfg.drone, battery = ?self.battery_pct, "link up");
    }

    fn land_in_flight(&mut self, why: &'static str, actions: &mut Vec<Action>) {
        actions.push(Action::Rc(HOVER));
        self.phase = Phase::Landing;
        self.flight = FlightState::Landing;
        self.counters.landed.get_or_insert(why);
    }

    fn on_state(&mut self, now: Instant, s: &TelloState, actions: &mut Vec<Action>) {
        self.last_state = Some(now);
        self.link = LinkState::Connected;
        self.height_cm = s.height_cm;
        self.on_battery(f64::from(s.battery_pct), actions);
        actions.push(Action::Telemetry(*s, self.link, self.flight));
        match self.phase {
            Phase::Battery { .. } => {
                self.first_state = Some(*s);
                self.decide(now, actions);
            }
            Phase::TakingOff { .. } if self.height_cm >= AIRBORNE_CM => {
                tracing::warn!(
                    "no reply to `takeoff`, but the drone reports {} cm: airborne",
                    self.height_cm
                );
                self.airborne(now);
            }
            _ => {}
        }
    }

    /// A battery reading; in flight, below `land_battery_pct` lands the drone (before the
    /// Tello's own forced landing, which gives no warning).
    fn on_battery(&mut self, pct: f64, actions: &mut Vec<Action>) {
        self.battery_pct = Some(pct);
        if self.phase == Phase::Flying && pct < self.cfg.land_battery_pct {
            tracing::warn!(
                "battery at {pct}% is below tello_link.land_battery_pct = {}%: landing",
                self.cfg.land_battery_pct
            );
            self.land_in_flight("low battery", actions);
        }
    }

    fn on_answer(
        &mut self,
        now: Instant,
        command: Command,
        reply: &Reply,
        actions: &mut Vec<Action>,
    ) {
        match (self.phase, command) {
            (Phase::Handshake { .. }, Command::Sdk) => match reply {
                Reply::Ok => {
                    self.phase = Phase::Battery {
                        since: now,
                        asked: 0,
                    }
                }
                r => self.exit(
                    Err(format!(
                        "the drone at {} answered `command` with {r:?}",
                        self.cfg.drone
                    )),
                    actions,
                ),
            },
            (Phase::Battery { .. }, Command::Read(Query::Battery)) => {
                if let Some(b) = reply.number() {
                    self.battery_pct = Some(b);
                }
                self.decide(now, actions);
            }
            (Phase::TakingOff { .. }, Command::Takeoff) => match reply {
                Reply::Ok => self.airborne(now),
                r => self.exit(Err(format!("take-off refused: {r}")), actions),
            },
            (_, Command::Read(Query::Battery)) => {
                if let Some(b) = reply.number() {
                    self.on_battery(b, actions);
                }
            }
            (Phase::Landing, Command::Land) if *reply == Reply::Ok => {
                self.phase = Phase::Ground;
                self.flight = FlightState::Landed;
            }
            (Phase::FinalLanding { .. }, Command::Land) => {
                self.flight = FlightState::Landed;
                self.exit(Ok(()), actions);
            }
            _ => {}
        }
    }

    fn on_timeout(&mut self, command: Command, actions: &mut Vec<Action>) {
        match (self.phase, command) {
            (Phase::Handshake { tries }, Command::Sdk) => {
                if tries < self.cfg.handshake_attempts {
                    self.phase = Phase::Handshake { tries: tries + 1 };
                    self.retry(Command::Sdk, self.reply_timeout(), actions);
                } else {
                    let e = format!(
                        "no answer to `command` from {} after {} attempts of {} s",
                        self.cfg.drone, self.cfg.handshake_attempts, self.cfg.reply_timeout_s
                    );
                    self.exit(Err(e), actions);
                }
            }
            (Phase::Battery { since, asked }, Command::Read(Query::Battery)) => {
                if asked < self.cfg.handshake_attempts {
                    self.phase = Phase::Battery {
                        since,
                        asked: asked + 1,
                    };
                    self.retry(command, self.reply_timeout(), actions);
                } else {
                    // Unknown: decided without (a take-off then refuses).
                    self.decide(since, actions);
                }
            }
            (Phase::TakingOff { tries }, Command::Takeoff) if tries >= TAKEOFF_TRIES => {
                let e = format!(
                    "no answer to `takeoff` ({TAKEOFF_TRIES} tries of {} s) and the drone reports {} cm",
                    self.cfg.takeoff_timeout_s, self.height_cm
                );
                self.exit(Err(e), actions);
            }
            (Phase::FinalLanding { tries }, Command::Land) => {
                if tries < LAND_TRIES {
                    self.phase = Phase::FinalLanding { tries: tries + 1 };
                    self.retry(Command::Land, LAND_REPLY_WAIT, actions);
                } else {
                    tracing::error!("no answer to `land`: the drone may still be flying");
                    self.exit(Ok(()), actions);
                }
            }
            // A lost `takeoff` reply is re-sent on a later turn, while still on the ground.
            _ => {}
        }
    }

    /// After the handshake and the first state (or the battery asked for): take over an
    /// airborne drone, or take off, or stay down.
    fn decide(&mut self, now: Instant, actions: &mut Vec<Action>) {
        let first = self.first_state;
        // A link restarted mid-flight (it crashed, or was killed) finds the drone up: it
        // takes over where it is. A second `takeoff` would be refused; hovering is safe.
        if first.is_some_and(|s| s.height_cm >= AIRBORNE_CM) {
            tracing::warn!(
                battery = ?self.battery_pct,
                "the drone is airborne already (a restarted link): taking over, no take-off"
            );
            actions.push(Action::Say(
                "tello_link: drone airborne at start, taking over".into(),
            ));
            actions.push(Action::Rc(HOVER));
            self.airborne(now);
            return;
        }
        if self.start == Start::TakeOver {
            // A supervisor's restart never takes off. A drone whose state says it is down is
            // left alone; one that says nothing may be up and deaf, so it is told to land
            // (harmless on the ground).
            if first.is_some() {
                actions.push(Action::Say(
                    "tello_link: the drone is not airborne: nothing to take over".into(),
                ));
                self.exit(Ok(()), actions);
            } else {
                tracing::warn!("no state from the drone: landing it, in case it is airborne");
                actions.push(Action::Say(
                    "tello_link: no state from the drone: sent land".into(),
                ));
                self.final_land(actions);
            }
            return;
        }
        if !self.cfg.takeoff {
            self.phase = Phase::Ground;
            self.last_state.get_or_insert(now);
            return;
        }
        match self.battery_pct {
            Some(b) if b < self.cfg.min_battery_pct => {
                let e = format!(
                    "battery at {b}% is below tello_link.min_battery_pct = {}%: refusing to take off",
                    self.cfg.min_battery_pct
                );
                self.exit(Err(e), actions);
            }
            Some(_) if self.cfg.wait_for_pilot => {
                tracing::info!("ready: taking off at the pilot's first command");
                self.phase = Phase::AwaitPilot;
            }
            Some(_) => self.phase = Phase::TakingOff { tries: 0 },
            None => self.exit(
                Err("the drone did not report its battery: refusing to take off".into()),
                actions,
            ),
        }
    }

    /// Shutdown: land if the drone may be up (retried: a lost `land` must not leave it up),
    /// else exit.
    fn shutdown(&mut self, actions: &mut Vec<Action>) {
        match self.phase {
            Phase::Done | Phase::FinalLanding { .. } => {}
            // Interrupted during take-off: it may be airborne.
            Phase::TakingOff { .. } | Phase::Flying | Phase::Landing => {
                self.counters.landed.get_or_insert("shutdown");
                self.final_land(actions);
            }
            Phase::Begin
            | Phase::Handshake { .. }
            | Phase::Battery { .. }
            | Phase::AwaitPilot
            | Phase::Ground => {
                self.exit(Ok(()), actions);
            }
        }
    }

    /// Hover, then `land` three times at once (a lost datagram cannot keep the drone up; a
    /// second `land` is harmless), then `land` awaited up to [`LAND_TRIES`] times. Any
    /// command in flight is abandoned.
    fn final_land(&mut self, actions: &mut Vec<Action>) {
        actions.push(Action::Rc(HOVER));
        actions.push(Action::Abandon);
        for _ in 0..3 {
            actions.push(Action::SendUnmatched(Command::Land));
        }
        if matches!(self.flight, FlightState::Flying | FlightState::Landing) {
            self.flight = FlightState::Landing;
        }
        self.phase = Phase::FinalLanding { tries: 1 };
        self.retry(Command::Land, LAND_REPLY_WAIT, actions);
    }
}
