//! [`CommandWatchdog`]: what the drone side (sim_world, tello_link) flies in real time. A
//! velocity command holds until its own deadline; after that the drone hovers until a newer
//! command comes. Commands for an older tick than the one flown, for a tick more than two
//! ahead of the clock, past their deadline, or not finite are rejected and counted, never
//! flown.

use shared_types::VelocityCommand;

/// Why a command was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// Its tick is not newer than the command being flown (a late or repeated answer).
    OldTick,
    /// Its tick is more than two ticks ahead of the clock (a confused or hostile sender;
    /// taken, it would lock out every honest command after it).
    FutureTick,
    /// Its deadline had passed when it arrived.
    Late,
    /// A velocity is NaN or infinite.
    NotFinite,
}

/// The command in force and the counters of what was refused.
#[derive(Debug, Clone)]
pub struct CommandWatchdog {
    period_ns: u64,
    max_hold_ns: u64,
    last_step: Option<u64>,
    velocity: [f32; 3],
    valid_until_ns: u64,
    expired: bool,
    /// Commands rejected as old ticks.
    pub old_ticks: u64,
    /// Commands rejected as ticks from the future.
    pub future_ticks: u64,
    /// Commands rejected as late.
    pub late: u64,
    /// Commands rejected as not finite.
    pub not_finite: u64,
    /// Times the command stream stopped (hover began because the deadline passed).
    pub expiries: u64,
}

impl CommandWatchdog {
    /// A watchdog for a control period of `period_ns`: no command holds longer than two
    /// periods after it arrives, whatever deadline it claims.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            max_hold_ns: 2 * period_ns,
            last_step: None,
            velocity: [0.0; 3],
            valid_until_ns: 0,
            expired: true,
            old_ticks: 0,
            future_ticks: 0,
            late: 0,
            not_finite: 0,
            expiries: 0,
        }
    }

    /// Offers a command received at `now_ns` (monotonic).
    pub fn offer(&mut self, c: &VelocityCommand, now_ns: u64) -> Result<(), Rejected> {
        if self.last_step.is_some_and(|s| c.header.step <= s) {
            self.old_ticks += 1;
            return Err(Rejected::OldTick);
        }
        // Ticks are on the shared monotonic grid (runtime::TickClock).
        if crate::tick_clock::is_future_tick(c.header.step, now_ns, self.period_ns) {
            self.future_ticks += 1;
            return Err(Rejected::FutureTick);
        }
        if c.deadline_ns <= now_ns {
            self.late += 1;
            return Err(Rejected::Late);
        }
        let v = [c.vx, c.vy, c.vz];
        if !v.iter().all(|x| x.is_finite()) {
            self.not_finite += 1;
            return Err(Rejected::NotFinite);
        }
        self.last_step = Some(c.header.step);
        self.velocity = v;
        self.valid_until_ns = c.deadline_ns.min(now_ns + self.max_hold_ns);
        self.expired = false;
        Ok(())
    }

    /// The velocity to fly at `now_ns`: the command in force, or `None` (hover) once its
    /// deadline has passed. The first `None` after a command counts one expiry.
    pub fn current(&mut self, now_ns: u64) -> Option<[f32; 3]> {
        if now_ns < self.valid_until_ns {
            return Some(self.velocity);
        }
        if !self.expired {
            self.expired = true;
            self.expiries += 1;
        }
        None
    }

    /// The velocity of the newest command taken (in force until [`Self::valid_until_ns`]).
    pub fn velocity(&self) -> [f32; 3] {
        self.velocity
    }

    /// When the command in force stops being valid (monotonic ns; 0 before any command).
    pub fn valid_until_ns(&self) -> u64 {
        self.valid_until_ns
    }

    /// The tick of the newest command taken.
    pub fn last_step(&self) -> Option<u64> {
        self.last_step
    }

    /// Commands rejected, all reasons.
    pub fn rejected(&self) -> u64 {
        self.old_ticks + self.future_ticks + self.late + self.not_finite
    }
}
