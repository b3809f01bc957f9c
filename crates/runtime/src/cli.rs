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
    /// iceoryx2 prefix of this run, replacing `[bus] prefix` (launch.sh gives every run its
    /// own; tests give every test its own).
    #[arg(long)]
    pub prefix: Option<String>,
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
