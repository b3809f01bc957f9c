//! [`ProcessArgs`]: the command-line flags every process shares.

use std::path::PathBuf;

use crate::bus::BusConfig;
use crate::config::{ConfigError, MissionFile};

/// Flags shared by every process (flatten into the process's own clap struct).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Mission file.
    #[arg(long, default_value = "config/default.toml")]
    pub config: PathBuf,
    /// iceoryx2 prefix of this run, replacing `[bus] prefix` (the launcher gives every run its
    /// own; tests give every test its own).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Clock mode, replacing `[clock] mode` (the launcher's `--lockstep`).
    #[arg(long, value_enum)]
    pub clock: Option<crate::config::ClockMode>,
}

impl ProcessArgs {
    /// Loads the mission file and its `[bus]` section, with the prefix override applied.
    pub fn load(&self) -> Result<(MissionFile, BusConfig), ConfigError> {
        let mission = MissionFile::load(&self.config)?;
        let mut bus = mission.bus()?;
        if let Some(prefix) = &self.prefix {
            bus.prefix = prefix.clone();
        }
        Ok((mission, bus))
    }
}

/// What a pipeline process has once started: its mission, clock, seed, bus node and
/// shutdown flag.
#[derive(Debug)]
pub struct ProcessContext {
    /// The mission file.
    pub mission: MissionFile,
    /// Its `[clock]`.
    pub clock: crate::config::ClockConfig,
    /// Its `[launch] seed`.
    pub seed: u64,
    /// The process's bus node.
    pub bus: crate::bus::Bus,
    /// Set by SIGINT/SIGTERM.
    pub shutdown: crate::shutdown::Shutdown,
}

/// Starting a process failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StartError {
    /// The mission file is unreadable or invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The signal handler could not be installed.
    #[error(transparent)]
    Shutdown(#[from] crate::error::ShutdownError),
    /// The bus could not be opened.
    #[error(transparent)]
    Bus(#[from] crate::error::BusError),
    /// The run's clock could not be followed from the other host.
    #[error(transparent)]
    Follow(#[from] crate::clock_follow::FollowError),
}

impl ProcessArgs {
    /// Loads the mission, installs the SIGINT/SIGTERM handler and opens the node `name`; on a
    /// host that follows another's clock (`[clock] reference = "tunnel"`), returns once the
    /// process runs on it.
    pub fn start(&self, name: &str) -> Result<ProcessContext, StartError> {
        self.start_with(name, true)
    }

    /// As [`ProcessArgs::start`], on this host's own clock whatever the mission says: the
    /// tunnel's, which measures the other host's clock for the rest.
    pub fn start_on_host_clock(&self, name: &str) -> Result<ProcessContext, StartError> {
        self.start_with(name, false)
    }

    fn start_with(&self, name: &str, may_follow: bool) -> Result<ProcessContext, StartError> {
        let (mission, bus_cfg) = self.load()?;
        let mut clock = mission.clock()?;
        if let Some(mode) = self.clock {
            clock.mode = mode;
        }
        let seed = mission.launch()?.seed;
        let shutdown = crate::shutdown::Shutdown::install()?;
        let bus = crate::bus::Bus::open(&bus_cfg, name)?;
        // A process restarted after a crash (or kill -9) finds its predecessor's node: reclaim
        // its ports so publishers and subscribers of the run do not count a dead peer.
        // A predecessor's log forwarding node is its own forwarder's to clean, later.
        match bus.cleanup_dead_nodes_except(crate::log_forward::NODE_SUFFIX) {
            Ok(dead) if !dead.is_empty() => tracing::warn!(?dead, "cleaned up dead nodes"),
            Ok(_) => {}
            Err(e) => tracing::warn!("looking for dead nodes: {e}"),
        }
        // A host that follows another's clock acts on no clock before it has the other's.
        if may_follow && clock.follows_tunnel() {
            let timeout = std::time::Duration::from_secs_f64(clock.follow_timeout_s);
            crate::clock_follow::start_following(&bus_cfg, name, Some(timeout))?;
        }
        // The process's log lines go into the flight log too; without them it still flies.
        if let Err(e) =
            crate::log_forward::start_forwarding(&bus_cfg, name, crate::log_forward::OPEN_DELAY)
        {
            tracing::warn!("log lines stay on stderr only: {e}");
        }
        Ok(ProcessContext {
            mission,
            clock,
            seed,
            bus,
            shutdown,
        })
    }
}

/// The body of a process's `main`: logging to stderr (and the bus, once started), the
/// body's error (with its causes, through the alternate `{:#}` format) logged, and the exit
/// code. The log lines still queued, that error among them, are published before it returns.
pub fn process_main<E: std::fmt::Display>(
    body: impl FnOnce() -> Result<std::process::ExitCode, E>,
) -> std::process::ExitCode {
    crate::logging::init_logging();
    let code = body().unwrap_or_else(|e| {
        tracing::error!("{e:#}");
        std::process::ExitCode::FAILURE
    });
    crate::log_forward::stop_forwarding();
    crate::clock_follow::stop_following();
    code
}
