//! The link's protocol on scripted event sequences: [`LinkMachine::step`] with the time and
//! what the client saw, no sockets.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use runtime::config::MissionFile;
use shared_types::{FlightState, ProcessState};
use tello_link::{Action, Input, LinkConfig, LinkMachine, Start, HOVER};
use tello_protocol::{Command, Event, Query, Reply, TelloState};

fn config(extra: &str) -> LinkConfig {
    let text = format!(
        "[launch]\nprocesses = []\nseed = 1\n\n[bus]\nprefix = \"unused_\"\n\n\
         [tello_link]\ndrone = \"127.0.0.1:8889\"\nhandshake_attempts = 2\n{extra}\n"
    );
    LinkConfig::from_mission(&MissionFile::parse("m.toml".into(), text).unwrap()).unwrap()
}

fn state(height_cm: i32, battery_pct: i32) -> TelloState {
    TelloState {
        height_cm,
        battery_pct,
        ..Default::default()
    }
}

/// A machine driven by hand: the clock, and the actions of every step.
struct Script {
    m: LinkMachine,
    now: Instant,
    actions: Vec<Action>,
}

impl Script {
    fn new(cfg: LinkConfig, start: Start) -> Self {
        Self {
            m: LinkMachine::new(cfg, start),
            now: Instant::now(),
            actions: Vec::new(),
        }
    }

    fn at(&mut self, secs: f64) -> &mut Self {
        self.now += Duration::from_secs_f64(secs);
        self
    }

    fn tick(&mut self, velocity: Option<[f32; 3]>) -> Vec<Action> {
        self.input(Input::Tick {
            velocity,
            ready: true,
        })
    }

    fn event(&mut self, e: Event) -> Vec<Action> {
        self.input(Input::Client(&e))
    }

    fn input(&mut self, input: Input<'_>) -> Vec<Action> {
        self.m.step(self.now, input, &mut self.actions);
        std::mem::take(&mut self.actions)
    }

    fn answer(&mut self, command: Command, reply: Reply) -> Vec<Action> {
        self.event(Event::Answered { command, reply })
    }

    /// Handshake answered, first state on the ground with `battery`: taking off next.
    fn up_to_ground(&mut self, battery: i32) {
        let sent = self.tick(None);
        assert!(sends(&sent, Command::Sdk), "{sent:?}");
        self.answer(Command::Sdk, Reply::Ok);
        self.at(0.1).event(Event::State(state(0, battery)));
    }

    /// Up to flying, after a take-off answered `ok`.
    fn up_to_flying(&mut self) {
        self.up_to_ground(90);
        let sent = self.at(0.1).tick(None);
        assert!(sends(&sent, Command::Takeoff), "{sent:?}");
        assert_eq!(self.m.health(), ProcessState::Starting, "taking off");
        self.at(3.0).answer(Command::Takeoff, Reply::Ok);
        assert_eq!(self.m.flight(), FlightState::Flying);
        assert_eq!(self.m.health(), ProcessState::Running);
    }
}

fn sends(actions: &[Action], command: Command) -> bool {
    actions.iter().any(|a| match a {
        Action::Send { command: c, .. } | Action::Retry { command: c, .. } => *c == command,
        Action::SendUnmatched(c) => *c == command,
        _ => false,
    })
}

fn exit(actions: &[Action]) -> Option<&Result<(), String>> {
    actions.iter().find_map(|a| match a {
        Action::Exit(r) => Some(r),
        _ => None,
    })
}

#[test]
fn a_take_off_answered_ok_flies_the_commands_as_rc_and_hovers_when_they_lapse() {
    let mut s = Script::new(config(""), Start::Mission);
    s.up_to_flying();
    let a = s.at(0.05).tick(Some([0.5, 0.0, 0.0]));
    let rc = Command::rc_from_normalised(0.5, 0.0, 0.0, 0.0);
    assert!(a.contains(&Action::Rc(rc)), "{a:?}");
    // The same rc is not re-sent before rc_period_s (0.1 s), then it is.
    assert!(!s
        .at(0.05)
        .tick(Some([0.5, 0.0, 0.0]))
        .contains(&Action::Rc(rc)));
    assert!(s
        .at(0.06)
        .tick(Some([0.5, 0.0, 0.0]))
        .contains(&Action::Rc(rc)));
    // The command lapses: hover at once, counted.
    assert!(s.at(0.05).tick(None).contains(&Action::Rc(HOVER)));
    assert_eq!(s.m.counters().hovers, 1);
}

#[test]
fn a_lost_take_off_reply_is_resolved_from_the_state_never_by_a_second_takeoff() {
    let mut s = Script::new(config(""), Start::Mission);
    s.up_to_ground(90);
    assert!(sends(&s.at(0.1).tick(None), Command::Takeoff));
    // No reply, but the state shows it climbing: airborne, and no second takeoff.
    s.at(1.0).event(Event::State(state(60, 90)));
    assert_eq!(s.m.flight(), FlightState::Flying);
    s.at(9.0).event(Event::TimedOut {
        command: Command::Takeoff,
    });
    for _ in 0..5 {
        assert!(!sends(&s.at(0.5).tick(Some([0.0; 3])), Command::Takeoff));
    }
}

#[test]
fn a_take_off_that_stays_on_the_ground_is_retried_then_given_up() {
    let mut s = Script::new(config(""), Start::Mission);
    s.up_to_ground(90);
    for attempt in 1..=3 {
        assert!(
            sends(&s.at(0.6).tick(None), Command::Takeoff),
            "attempt {attempt}"
        );
        // Nothing more while it is in flight.
        assert!(!sends(&s.at(0.1).tick(None), Command::Takeoff));
        s.at(0.1).event(Event::State(state(0, 90)));
        let a = s.at(10.0).event(Event::TimedOut {
            command: Command::Takeoff,
        });
        if attempt < 3 {
            assert!(exit(&a).is_none(), "{a:?}");
        } else {
            let e = exit(&a).unwrap().as_ref().unwrap_err();
            assert!(
                e.contains("no answer to `takeoff` (3 tries") && e.contains("0 cm"),
                "{e}"
            );
        }
    }
}

#[test]
fn command_silence_lands_the_drone_until_land_is_answered() {
    let mut s = Script::new(config("land_after_s = 3.0"), Start::Mission);
    s.up_to_flying();
    s.at(0.1).tick(Some([0.2, 0.0, 0.0]));
    // The battery query (every status_period_s, 2 s) is answered.
    assert!(sends(&s.at(2.0).tick(None), Command::Read(Query::Battery)));
    s.answer(Command::Read(Query::Battery), Reply::Value("80".into()));
    assert_eq!(s.m.flight(), FlightState::Flying, "2 s: still hovering");
    let a = s.at(1.1).tick(None);
    assert!(a.contains(&Action::Rc(HOVER)), "{a:?}");
    assert_eq!(
        s.m.flight(),
        FlightState::Landing,
        "3.1 s without a command"
    );
    assert_eq!(s.m.counters().landed, Some("command silence"));
    assert!(sends(&s.at(0.1).tick(None), Command::Land));
    s.at(0.5).event(Event::TimedOut {
        command: Command::Land,
    });
    assert!(sends(&s.at(0.6).tick(None), Command::Land), "retried");
    s.at(0.2).answer(Command::Land, Reply::Ok);
    assert_eq!(s.m.flight(), FlightState::Landed);
    // Landed: no more rc or land.
    assert!(s.at(0.5).tick(Some([0.3, 0.0, 0.0])).is_empty());
}

#[test]
fn a_low_battery_in_flight_lands_the_drone() {
    let mut s = Script::new(config("land_battery_pct = 12.0"), Start::Mission);
    s.up_to_flying();
    s.at(0.1).event(Event::State(state(120, 13)));
    assert_eq!(s.m.flight(), FlightState::Flying);
    let a = s.at(0.1).event(Event::State(state(120, 11)));
    assert!(a.contains(&Action::Rc(HOVER)), "{a:?}");
    assert_eq!(s.m.flight(), FlightState::Landing);
    assert_eq!(s.m.counters().landed, Some("low battery"));
    assert!(sends(&s.at(0.1).tick(Some([0.5, 0.0, 0.0])), Command::Land));
    // The `battery?` query's answer counts too.
    let mut q = Script::new(config("land_battery_pct = 12.0"), Start::Mission);
    q.up_to_flying();
    q.at(0.1)
        .answer(Command::Read(Query::Battery), Reply::Value("9".into()));
    assert_eq!(q.m.flight(), FlightState::Landing);
}

#[test]
fn a_low_battery_on_the_ground_refuses_take_off() {
    let mut s = Script::new(config("min_battery_pct = 30.0"), Start::Mission);
    let sent = s.tick(None);
    assert!(sends(&sent, Command::Sdk));
    s.answer(Command::Sdk, Reply::Ok);
    let a = s.at(0.1).event(Event::State(state(0, 15)));
    let e = exit(&a).unwrap().as_ref().unwrap_err();
    assert!(
        e.contains("battery at 15%") && e.contains("refusing to take off"),
        "{e}"
    );
}

#[test]
fn a_silent_drone_fails_the_handshake_after_its_attempts() {
    let mut s = Script::new(config(""), Start::Mission);
    assert!(sends(&s.tick(None), Command::Sdk));
    let a = s.at(0.5).event(Event::TimedOut {
        command: Command::Sdk,
    });
    assert!(sends(&a, Command::Sdk), "retried at once: {a:?}");
    let a = s.at(0.5).event(Event::TimedOut {
        command: Command::Sdk,
    });
    let e = exit(&a).unwrap().as_ref().unwrap_err();
    assert!(
        e.contains("no answer to `command`") && e.contains("2 attempts"),
        "{e}"
    );
}

#[test]
fn a_take_over_hovers_an_airborne_drone_and_leaves_a_grounded_one() {
    // Airborne: sticks centred before the handshake, then flying without a take-off.
    let mut s = Script::new(config(""), Start::TakeOver);
    let first = s.tick(None);
    assert_eq!(first.first(), Some(&Action::Rc(HOVER)), "{first:?}");
    s.answer(Command::Sdk, Reply::Ok);
    s.at(0.1).event(Event::State(state(100, 80)));
    assert_eq!(s.m.flight(), FlightState::Flying);
    assert!(!sends(&s.at(0.5).tick(None), Command::Takeoff));

    // On the ground: nothing to take over, exits without a land.
    let mut g = Script::new(config(""), Start::TakeOver);
    g.tick(None);
    g.answer(Command::Sdk, Reply::Ok);
    let a = g.at(0.1).event(Event::State(state(0, 80)));
    assert_eq!(exit(&a), Some(&Ok(())));
    assert!(!sends(&a, Command::Land));
}

#[test]
fn a_take_over_of_a_drone_that_sends_no_state_lands_it() {
    let mut s = Script::new(config(""), Start::TakeOver);
    s.tick(None);
    s.answer(Command::Sdk, Reply::Ok);
    // No state for 2 s: the battery is asked for (the answer does not fit: timeouts).
    let a = s.at(2.1).tick(None);
    assert!(sends(&a, Command::Read(Query::Battery)), "{a:?}");
    let a = s.at(0.5).event(Event::TimedOut {
        command: Command::Read(Query::Battery),
    });
    assert!(sends(&a, Command::Read(Query::Battery)), "{a:?}");
    let a = s.at(0.5).event(Event::TimedOut {
        command: Command::Read(Query::Battery),
    });
    assert!(sends(&a, Command::Land), "landed in case it is up: {a:?}");
    let a = s.at(0.3).answer(Command::Land, Reply::Ok);
    assert_eq!(exit(&a), Some(&Ok(())));
}

#[test]
fn shutdown_in_flight_lands_with_redundant_lands_and_gives_up_after_three_waits() {
    let mut s = Script::new(config(""), Start::Mission);
    s.up_to_flying();
    let a = s.at(0.1).input(Input::Shutdown);
    assert_eq!(a[0], Action::Rc(HOVER));
    assert_eq!(a[1], Action::Abandon);
    let unmatched = a
        .iter()
        .filter(|x| **x == Action::SendUnmatched(Command::Land))
        .count();
    assert_eq!(unmatched, 3);
    assert!(matches!(
        a.last(),
        Some(Action::Retry {
            command: Command::Land,
            ..
        })
    ));
    for _ in 0..2 {
        let a = s.at(0.25).event(Event::TimedOut {
            command: Command::Land,
        });
        assert!(sends(&a, Command::Land));
    }
    let a = s.at(0.25).event(Event::TimedOut {
        command: Command::Land,
    });
    assert_eq!(exit(&a), Some(&Ok(())), "given up after 3 waits: {a:?}");
    assert_eq!(s.m.counters().landed, Some("shutdown"));

    // On the ground, shutdown just exits.
    let mut g = Script::new(config("takeoff = false"), Start::Mission);
    g.up_to_ground(90);
    let a = g.at(0.1).input(Input::Shutdown);
    assert_eq!(exit(&a), Some(&Ok(())));
    assert!(!sends(&a, Command::Land));
}

#[test]
fn waiting_for_the_pilot_it_takes_off_at_its_first_command_and_not_before() {
    let mut s = Script::new(config("wait_for_pilot = true"), Start::Mission);
    s.up_to_ground(90);
    // Ready, no command: it stays on the ground, however long (no land either).
    for _ in 0..40 {
        let a = s.at(0.5).tick(None);
        assert!(
            !sends(&a, Command::Takeoff) && !sends(&a, Command::Land),
            "{a:?}"
        );
    }
    assert_eq!(s.m.flight(), FlightState::Landed);
    let a = s.at(0.1).tick(Some([0.2, 0.0, 0.0]));
    assert!(sends(&a, Command::Takeoff), "{a:?}");
    s.at(3.0).answer(Command::Takeoff, Reply::Ok);
    assert_eq!(s.m.flight(), FlightState::Flying);
}
