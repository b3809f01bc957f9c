//! [`supervise`]: one run of a process set — started in `[launch] processes` order (the
//! logger waited for), watched until the run ends, a process that dies restarted per its
//! `[launch] restart` policy, then everything stopped in the `[launch]` stop order.

use std::time::{Duration, Instant};

use runtime::config::{LaunchConfig, Restart};
use runtime::Shutdown;

use crate::process_set::{is_clean_exit, ProcessSet, Stopped};
use crate::{LaunchError, LOGGER};

/// How long the logger has to open its log before the run is abandoned (a loaded machine
/// can take seconds to start it).
pub const LOGGER_START_TIMEOUT: Duration = Duration::from_secs(30);

/// How often the set is looked at.
const POLL: Duration = Duration::from_millis(20);

/// When a run ends besides a process ending.
#[derive(Debug, Clone)]
pub struct Until {
    /// After this long.
    pub deadline: Option<Duration>,
    /// When this is requested (SIGINT, SIGTERM, SIGHUP to the launcher).
    pub shutdown: Shutdown,
}

/// Why the run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum End {
    /// Its deadline passed.
    Deadline,
    /// A signal asked the launcher to stop.
    Signal,
    /// A process ended (exit 0: e.g. the simulator after its flight), or died and was not
    /// to be restarted (any more).
    Exited {
        /// The process.
        name: String,
        /// How (`exit status: 0`, `signal: 9 (SIGKILL)`, ...).
        how: String,
    },
}

/// What the supervisor did as it happened, for whoever shows it.
#[derive(Debug)]
pub enum Event<'a> {
    /// A process died and is started again.
    Restarted {
        /// The process.
        name: &'a str,
        /// How it died.
        how: &'a str,
        /// The policy.
        restart: Restart,
    },
    /// A process died and its restarts are used up.
    NoMoreRestarts {
        /// The process.
        name: &'a str,
        /// How it died.
        how: &'a str,
    },
    /// A process stopped at the end of the run.
    Stopped(&'a Stopped),
}

/// What a run came to.
#[derive(Debug)]
pub struct Supervised {
    /// Why it ended.
    pub end: End,
    /// The processes restarted, and how each died.
    pub restarts: Vec<(String, String)>,
    /// The stop, in order.
    pub stops: Vec<Stopped>,
    /// Every instance that did not exit 0 (a death restarted from included), as
    /// `name (how)`.
    pub failures: Vec<String>,
}

impl Supervised {
    /// Whether every process exited 0 (none died, none was killed at the stop).
    pub fn clean(&self) -> bool {
        self.failures.is_empty()
    }
}

/// Starts `launch.processes` in `set` (after a logger, waits for its log), supervises them
/// until `until` or a process ends, and stops them in `launch.stop_order()`. An error only if
/// the set could not be started (whatever did start is stopped first).
pub fn supervise(
    set: &mut ProcessSet,
    launch: &LaunchConfig,
    until: &Until,
    on: &mut dyn FnMut(Event<'_>),
) -> Result<Supervised, LaunchError> {
    let order = launch.stop_order();
    let order: Vec<&str> = order.iter().map(String::as_str).collect();
    if let Err(e) = start(set, launch) {
        set.stop(&order);
        return Err(e);
    }
    let started = Instant::now();
    let mut restarts = Vec::new();
    let end = loop {
        if let Some(end) = watch(set, launch, until, started, &mut restarts, on) {
            break end;
        }
        std::thread::sleep(POLL);
    };
    let stops = set.stop_each(&order, |s| on(Event::Stopped(s)));
    Ok(Supervised {
        end,
        restarts,
        stops,
        failures: set.failures(),
    })
}

fn start(set: &mut ProcessSet, launch: &LaunchConfig) -> Result<(), LaunchError> {
    for name in &launch.processes {
        set.spawn(name).map_err(|source| LaunchError::Spawn {
            name: name.clone(),
            source,
        })?;
        if name == LOGGER && !set.wait_for_log(LOGGER_START_TIMEOUT) {
            return Err(LaunchError::NoLog {
                log: set.logs.last().cloned().unwrap_or_default(),
                timeout_s: LOGGER_START_TIMEOUT.as_secs(),
            });
        }
    }
    Ok(())
}

/// One look at the set: the run's end, if this is it; a dead process restarted if its
/// policy and the run's restarts allow.
fn watch(
    set: &mut ProcessSet,
    launch: &LaunchConfig,
    until: &Until,
    started: Instant,
    restarts: &mut Vec<(String, String)>,
    on: &mut dyn FnMut(Event<'_>),
) -> Option<End> {
    if until.shutdown.requested() {
        return Some(End::Signal);
    }
    if until.deadline.is_some_and(|d| started.elapsed() >= d) {
        return Some(End::Deadline);
    }
    set.reap();
    // The latest instance of each process: an earlier one that died was dealt with.
    let ended = launch.processes.iter().find_map(|name| {
        let latest = set.procs.iter().rev().find(|p| &p.name == name)?;
        let (_, how) = latest.exited.as_ref()?;
        Some((name.clone(), how.clone()))
    })?;
    let (name, how) = ended;
    let restart = launch.restart_of(&name);
    let died = !is_clean_exit(&how);
    if !died || restart == Restart::Never {
        return Some(End::Exited { name, how });
    }
    if restarts.len() >= launch.max_restarts as usize {
        on(Event::NoMoreRestarts {
            name: &name,
            how: &how,
        });
        return Some(End::Exited { name, how });
    }
    on(Event::Restarted {
        name: &name,
        how: &how,
        restart,
    });
    restarts.push((name.clone(), how.clone()));
    match set.spawn_with(&name, restart.args()) {
        Ok(()) => None,
        Err(e) => Some(End::Exited {
            name,
            how: format!("{how}; its restart failed: {e}"),
        }),
    }
}
