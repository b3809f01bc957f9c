//! Typed configuration from a mission TOML file: one `[section]` per concern, each parsed
//! into a serde struct that rejects unknown keys, with errors naming the file and the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;

use crate::bus::BusConfig;

/// The sections of a mission file that are not a process's own: the run as a whole. Every
/// other section is named for the process that reads it (`[mpc_planner]`), so adding a
/// process adds no name here; the launcher checks each against the processes it can start
/// ([`MissionFile::check_sections`]).
pub const RUN_SECTIONS: &[&str] = &["bus", "clock", "dataset", "launch", "model", "preflight"];

/// How many missions deep `extends` may go.
const MAX_EXTENDS: usize = 4;

/// Loading or validating configuration failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("config {path}: cannot read: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML.
    #[error("config {path}: invalid TOML: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A top-level section that is neither a run section nor a process's.
    #[error(
        "config {path}: unknown section [{section}]: no process of that name (known: {known})"
    )]
    UnknownSection {
        /// The file.
        path: PathBuf,
        /// The section name.
        section: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A required section is absent.
    #[error("config {path}: missing section [{section}]")]
    MissingSection {
        /// The file.
        path: PathBuf,
        /// The section name.
        section: String,
    },
    /// A key is unknown, missing, of the wrong type or out of range.
    #[error("config {path}: key `{key}`: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted path of the key, section first (`logger.flush_period_s`).
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// How the processes of a run advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ClockMode {
    /// Each process on the wall clock; the planner's 4 Hz loop defines the tick.
    Realtime,
    /// The simulator publishes observation k and waits for command k; faster than real time
    /// and bit-for-bit reproducible.
    Lockstep,
}

/// Whose CLOCK_MONOTONIC a host's processes run on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockReference {
    /// This host's own: the only host of a run, or the one that leads (the drone side).
    #[default]
    Host,
    /// The leading host's, as this host's tunnel measures it (a base station): every process
    /// waits for the first measurement before it starts (`follow_timeout_s`).
    Tunnel,
}

/// How long a process on a following host waits for the tunnel's first clock measurement.
pub const DEFAULT_FOLLOW_TIMEOUT_S: f64 = 15.0;

/// The control period unless `[clock] period_s` says otherwise (the Tello's 0.25 s).
pub const DEFAULT_PERIOD_S: f64 = shared_types::CONTROL_PERIOD_NS as f64 * 1e-9;
/// How long lockstep waits for an awaited message unless `[clock]` says otherwise.
pub const DEFAULT_LOCKSTEP_TIMEOUT_S: f64 = 2.0;

/// The `[clock]` section.
#[serde_inline_default]
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockConfig {
    /// Real time or lockstep.
    pub mode: ClockMode,
    /// Control period.
    #[serde_inline_default(DEFAULT_PERIOD_S)]
    pub period_s: f64,
    /// In lockstep: how long to wait for the awaited message before counting a missed
    /// deadline.
    #[serde_inline_default(DEFAULT_LOCKSTEP_TIMEOUT_S)]
    pub lockstep_timeout_s: f64,
    /// Whose clock this host's processes run on (real time only).
    #[serde(default)]
    pub reference: ClockReference,
    /// Following: how long to wait for the first clock measurement.
    #[serde_inline_default(DEFAULT_FOLLOW_TIMEOUT_S)]
    pub follow_timeout_s: f64,
}

impl ClockConfig {
    /// The control period in nanoseconds (at least 1).
    pub fn period_ns(&self) -> u64 {
        ((self.period_s * 1e9) as u64).max(1)
    }

    /// Whether this host's processes follow the leading host's clock through the tunnel
    /// (only in real time: lockstep runs on the simulator's clock).
    pub fn follows_tunnel(&self) -> bool {
        self.reference == ClockReference::Tunnel && self.mode == ClockMode::Realtime
    }
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            mode: ClockMode::Realtime,
            period_s: DEFAULT_PERIOD_S,
            lockstep_timeout_s: DEFAULT_LOCKSTEP_TIMEOUT_S,
            reference: ClockReference::Host,
            follow_timeout_s: DEFAULT_FOLLOW_TIMEOUT_S,
        }
    }
}

/// The `[launch]` section: the run as a whole (read by the launcher and the logger).
#[serde_inline_default]
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchConfig {
    /// Processes to start, in order (the logger first, so it sees everything).
    pub processes: Vec<String>,
    /// Seed of every random stream of the run.
    pub seed: u64,
    /// Seconds until the run is stopped; until a process ends it when absent.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// What the launcher does when a process dies during the run, per process; a process
    /// not named here ends the run ([`Restart::Never`]).
    #[serde(default)]
    pub restart: BTreeMap<String, Restart>,
    /// Restarts a run allows in all (each death still fails the run).
    #[serde_inline_default(3)]
    pub max_restarts: u32,
    /// The order in which the processes are stopped at the end of the run; default: the
    /// reverse of `processes` (the link lands while the drone is still there; the logger,
    /// started first, stops last and hears everyone's last words).
    #[serde(default)]
    pub stop: Option<Vec<String>>,
    /// The process given the launcher's terminal (its keys: `teleop`). The terminal's
    /// Ctrl-C then reaches that process, not the launcher; teleop takes it as quit, and its
    /// end ends the run in order.
    #[serde(default)]
    pub terminal: Option<String>,
}

/// How a process that died during a run is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Restart {
    /// Not restarted: the run ends.
    Never,
    /// Started as it first was.
    Fresh,
    /// With `--take-over`: take over an airborne drone, never take off (tello_link).
    TakeOver,
    /// With `--rejoin`: join the path where the payload is, not at its start (mpc_planner).
    Rejoin,
}

impl Restart {
    /// The flags the restarted process gets after its usual ones.
    pub fn args(self) -> &'static [&'static str] {
        match self {
            Restart::Never | Restart::Fresh => &[],
            Restart::TakeOver => &["--take-over"],
            Restart::Rejoin => &["--rejoin"],
        }
    }
}

impl LaunchConfig {
    /// How `process` is restarted.
    pub fn restart_of(&self, process: &str) -> Restart {
        self.restart.get(process).copied().unwrap_or(Restart::Never)
    }

    /// The stop order: `stop`, or the processes in reverse.
    pub fn stop_order(&self) -> Vec<String> {
        match &self.stop {
            Some(order) => order.clone(),
            None => self.processes.iter().rev().cloned().collect(),
        }
    }
}

/// The `[model]` section: the one learned model of a mission, which the latent estimator and
/// a model-based planner both load (each estimate carries the file's hash; the planner
/// refuses one inferred through another model).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The model file, relative to the mission file.
    pub path: PathBuf,
    /// When the file is absent, the launcher trains it (`train`: data collected by
    /// `sim_world collect` on this mission's rig, once) or refuses to start (`require`).
    #[serde(default)]
    pub missing: MissingModel,
}

/// What the launcher does when the mission's model file does not exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingModel {
    /// Collect data in the simulator on the mission's rig and train it (once, cached).
    #[default]
    Train,
    /// Refuse to start (a model that must come from elsewhere, e.g. real-rig data).
    Require,
}

/// Deep-merges `patch` into `base`: tables merge, arrays of tables are appended to,
/// everything else is replaced.
pub fn merge_toml(base: &mut toml::Table, patch: toml::Table) {
    for (k, v) in patch {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(p)) => merge_toml(b, p),
            (Some(toml::Value::Array(b)), toml::Value::Array(p))
                if !p.is_empty() && p.iter().all(toml::Value::is_table) =>
            {
                b.extend(p)
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// A parsed mission file.
#[derive(Debug, Clone)]
pub struct MissionFile {
    path: PathBuf,
    text: String,
    table: toml::Table,
}

impl MissionFile {
    /// Reads and parses `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref().to_path_buf();
        let text = std::fs::read_to_string(&path).map_err(|source| ConfigError::Read {
            path: path.clone(),
            source,
        })?;
        Self::parse(path, text)
    }

    /// Parses `text` as if read from `path`. A file whose top-level `extends` names another
    /// mission of its directory is that mission with this file merged over it (tables key
    /// by key): the two hosts of a split run each take the rig's mission and change only
    /// what differs. Its text is then the merged mission, which the log records whole.
    pub fn parse(path: PathBuf, text: String) -> Result<Self, ConfigError> {
        Self::parse_extending(path, text, 0)
    }

    fn parse_extending(path: PathBuf, text: String, depth: usize) -> Result<Self, ConfigError> {
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| ConfigError::Syntax {
            path: path.clone(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        let Some(base) = table.remove("extends") else {
            return Ok(Self { path, text, table });
        };
        let invalid = |message: &str| ConfigError::Invalid {
            path: path.clone(),
            key: "extends".into(),
            message: message.into(),
        };
        let Some(name) = base
            .as_str()
            .filter(|n| Path::new(n).components().count() == 1)
        else {
            // The base's relative paths (logs, models) then mean the same in both files.
            return Err(invalid("must name a mission file in the same directory"));
        };
        if depth >= MAX_EXTENDS {
            return Err(invalid(
                "missions extend each other in a loop (or too deep)",
            ));
        }
        let base_path = path.parent().unwrap_or(Path::new(".")).join(name);
        let base_text =
            std::fs::read_to_string(&base_path).map_err(|source| ConfigError::Read {
                path: base_path.clone(),
                source,
            })?;
        let mut merged = Self::parse_extending(base_path, base_text, depth + 1)?.table;
        merge_toml(&mut merged, table);
        let header = format!("# {} (extends {name}), merged\n", path.display());
        let text = header + &toml::to_string(&merged).unwrap_or_default();
        Ok(Self {
            path,
            text,
            table: merged,
        })
    }

    /// Rejects a top-level section that is neither a [`RUN_SECTIONS`] one nor named for one
    /// of `processes` (a typo such as `[mpc_planer]` would otherwise be ignored).
    pub fn check_sections(&self, processes: &[String]) -> Result<(), ConfigError> {
        let known = |s: &str| RUN_SECTIONS.contains(&s) || processes.iter().any(|p| p == s);
        match self.table.keys().find(|s| !known(s)) {
            None => Ok(()),
            Some(section) => {
                let mut names: Vec<&str> = RUN_SECTIONS.to_vec();
                names.extend(processes.iter().map(String::as_str));
                Err(ConfigError::UnknownSection {
                    path: self.path.clone(),
                    section: section.clone(),
                    known: names.join(", "),
                })
            }
        }
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file's text (recorded in each log's metadata).
    pub fn text(&self) -> &str {
        &self.text
    }

    /// A path named in the file, taken relative to the file's directory.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }

    /// Section `name`, which must exist.
    pub fn section<T: DeserializeOwned>(&self, name: &str) -> Result<T, ConfigError> {
        match self.table.get(name) {
            Some(value) => self.deserialize(name, value.clone()),
            None => Err(ConfigError::MissingSection {
                path: self.path.clone(),
                section: name.to_owned(),
            }),
        }
    }

    /// Section `name` as TOML (to be completed before [`MissionFile::deserialize_section`]).
    pub fn section_table(&self, name: &str) -> Result<toml::Table, ConfigError> {
        match self.table.get(name) {
            Some(toml::Value::Table(t)) => Ok(t.clone()),
            Some(_) => Err(self.invalid(name, "must be a table")),
            None => Err(ConfigError::MissingSection {
                path: self.path.clone(),
                section: name.to_owned(),
            }),
        }
    }

    /// Deserializes `value` as section `name` of this file (errors name the key in it).
    pub fn deserialize_section<T: DeserializeOwned>(
        &self,
        name: &str,
        value: toml::Table,
    ) -> Result<T, ConfigError> {
        self.deserialize(name, toml::Value::Table(value))
    }

    /// Section `name`, an absent one read as an empty table: every key its serde default (a
    /// section whose keys all have one, written on their fields, needs no `Default` too).
    pub fn section_or_empty<T: DeserializeOwned>(&self, name: &str) -> Result<T, ConfigError> {
        match self.table.get(name) {
            Some(value) => self.deserialize(name, value.clone()),
            None => self.deserialize(name, toml::Value::Table(toml::Table::new())),
        }
    }

    /// Section `name`, or the type's default when absent.
    pub fn section_or_default<T: DeserializeOwned + Default>(
        &self,
        name: &str,
    ) -> Result<T, ConfigError> {
        match self.table.get(name) {
            Some(value) => self.deserialize(name, value.clone()),
            None => Ok(T::default()),
        }
    }

    /// The `[bus]` section, with `iceoryx2_config` resolved against the file's directory.
    pub fn bus(&self) -> Result<BusConfig, ConfigError> {
        let mut bus: BusConfig = self.section("bus")?;
        bus.iceoryx2_config = bus.iceoryx2_config.map(|p| self.resolve(&p));
        Ok(bus)
    }

    /// The `[clock]` section (real time, 0.25 s, when absent).
    pub fn clock(&self) -> Result<ClockConfig, ConfigError> {
        let clock: ClockConfig = self.section_or_default("clock")?;
        if !(clock.period_s > 0.0 && clock.period_s.is_finite()) {
            return Err(self.invalid("clock.period_s", "must be a positive number of seconds"));
        }
        if !(clock.lockstep_timeout_s > 0.0 && clock.lockstep_timeout_s.is_finite()) {
            return Err(self.invalid(
                "clock.lockstep_timeout_s",
                "must be a positive number of seconds",
            ));
        }
        if !(clock.follow_timeout_s > 0.0 && clock.follow_timeout_s.is_finite()) {
            return Err(self.invalid(
                "clock.follow_timeout_s",
                "must be a positive number of seconds",
            ));
        }
        Ok(clock)
    }

    /// The `[launch]` section.
    pub fn launch(&self) -> Result<LaunchConfig, ConfigError> {
        // (`restart` may name a process this set leaves out — a mission patched to fly
        // without the link — so its names are the launcher's to check, against the
        // processes there are.)
        let launch: LaunchConfig = self.section("launch")?;
        if let Some(order) = &launch.stop {
            let mut a = order.clone();
            let mut b = launch.processes.clone();
            a.sort();
            b.sort();
            if a != b {
                return Err(self.invalid(
                    "launch.stop",
                    "must name each process of `launch.processes` once",
                ));
            }
        }
        if let Some(t) = launch.terminal.as_ref() {
            if !launch.processes.contains(t) {
                return Err(self.invalid(
                    "launch.terminal",
                    format!("{t:?} is not one of `launch.processes`"),
                ));
            }
        }
        Ok(launch)
    }

    /// The `[model]` section, its path resolved against the file's directory.
    pub fn model(&self) -> Result<ModelConfig, ConfigError> {
        let mut model: ModelConfig = self.section("model")?;
        model.path = self.resolve(&model.path);
        Ok(model)
    }

    /// The `[model]` section if the mission has one.
    pub fn model_if_any(&self) -> Result<Option<ModelConfig>, ConfigError> {
        match self.table.contains_key("model") {
            true => self.model().map(Some),
            false => Ok(None),
        }
    }

    /// An error if section `section` still has `key`, which moved to `to`: an old mission
    /// file gets told where, not just "unknown field".
    pub fn refuse_moved(&self, section: &str, key: &str, to: &str) -> Result<(), ConfigError> {
        let has = self
            .table
            .get(section)
            .and_then(toml::Value::as_table)
            .is_some_and(|t| t.contains_key(key));
        match has {
            true => Err(self.invalid(&format!("{section}.{key}"), format!("moved to {to}"))),
            false => Ok(()),
        }
    }

    /// An [`ConfigError::Invalid`] for `key` of this file, for checks serde cannot express.
    pub fn invalid(&self, key: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.clone(),
            key: key.to_owned(),
            message: message.into(),
        }
    }

    fn deserialize<T: DeserializeOwned>(
        &self,
        name: &str,
        value: toml::Value,
    ) -> Result<T, ConfigError> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let inner = e.path().to_string();
            let key = if inner == "." || inner.is_empty() {
                name.to_owned()
            } else {
                format!("{name}.{inner}")
            };
            let message = e.into_inner().message().to_owned();
            ConfigError::Invalid {
                path: self.path.clone(),
                key,
                message,
            }
        })
    }
}
