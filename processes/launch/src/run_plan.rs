//! [`RunPlan`]: what one run of a mission is, checked before anything starts — its process
//! set and policies (`[launch]`), the binaries, a bus prefix and a log of its own.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use runtime::config::{ClockMode, LaunchConfig, MissionFile};
use serde::Deserialize;

use crate::LaunchError;

/// What the command line asks of a run.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// The mission file.
    pub config: PathBuf,
    /// The directory of the built binaries.
    pub bin_dir: PathBuf,
    /// Seconds until the run is stopped, replacing `[launch] duration_s`.
    pub duration_s: Option<f64>,
    /// Every process on this clock, replacing `[clock] mode`.
    pub clock: Option<ClockMode>,
}

/// One run, planned.
#[derive(Debug)]
pub struct RunPlan {
    /// The mission.
    pub mission: MissionFile,
    /// Its `[launch]`.
    pub launch: LaunchConfig,
    /// The binaries.
    pub bin_dir: PathBuf,
    /// The mission's bus prefix (a run's own follows it: [`RunPlan::begin`]).
    pub bus_prefix: String,
    /// Where the log goes (`[logger] dir`).
    pub log_dir: PathBuf,
    /// When the run is stopped at the latest.
    pub deadline: Option<Duration>,
    /// Flags every process gets (the clock override).
    pub extra: Vec<String>,
}

/// The one key of `[logger]` the launcher reads (the logger checks the rest).
#[derive(Deserialize)]
struct LogDir {
    dir: PathBuf,
}

impl RunPlan {
    /// Reads and checks the mission: every process of `[launch] processes` built, every
    /// section a run's or a built process's (a typo is an error, not a section ignored).
    pub fn new(request: &RunRequest) -> Result<Self, LaunchError> {
        // Absolute: every process and the log's metadata name the same file wherever they
        // are read from (a replay resolves the mission's paths against it).
        let config =
            std::fs::canonicalize(&request.config).unwrap_or_else(|_| request.config.clone());
        let mission = MissionFile::load(&config)?;
        let launch = mission.launch()?;
        let built = processes_in(&request.bin_dir);
        if let Some(name) = launch.processes.iter().find(|p| !built.contains(p)) {
            return Err(LaunchError::NotBuilt {
                name: name.clone(),
                dir: request.bin_dir.clone(),
            });
        }
        mission.check_sections(&built)?;
        if let Some(p) = launch.restart.keys().find(|p| !built.contains(p)) {
            return Err(mission
                .invalid(&format!("launch.restart.{p}"), "no process of that name")
                .into());
        }
        let bus = mission.bus()?;
        let log_dir: LogDir = mission.section("logger")?;
        let duration_s = request.duration_s.or(launch.duration_s);
        let deadline = match duration_s {
            Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
            Some(_) => {
                return Err(mission
                    .invalid("launch.duration_s", "must be a positive number of seconds")
                    .into())
            }
            None => None,
        };
        let extra = match request.clock {
            Some(ClockMode::Lockstep) => vec!["--clock".to_owned(), "lockstep".to_owned()],
            Some(ClockMode::Realtime) => vec!["--clock".to_owned(), "realtime".to_owned()],
            None => Vec::new(),
        };
        Ok(Self {
            bus_prefix: bus.prefix,
            log_dir: mission.resolve(&log_dir.dir),
            mission,
            launch,
            bin_dir: request.bin_dir.clone(),
            deadline,
            extra,
        })
    }

    /// The run's id, stamped now (when it starts: after a first run's model is trained).
    pub fn begin(&self) -> RunId {
        let id = format!("{}_{}", local_time_stamp(), std::process::id());
        RunId {
            prefix: format!("{}{id}_", self.bus_prefix),
            log_stem: format!("run-{id}"),
            id,
        }
    }
}

/// One run's names.
#[derive(Debug, Clone)]
pub struct RunId {
    /// Local time and the launcher's pid.
    pub id: String,
    /// Its bus prefix: the mission's, then the id.
    pub prefix: String,
    /// Its log's name without `.mcap`.
    pub log_stem: String,
}

/// The executables in `dir`: the processes a mission may name (and configure).
pub fn processes_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            e.metadata()
                .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| !n.contains('.'))
        .collect();
    names.sort();
    names
}

/// Local time as `YYYYmmdd_HHMMSS` (a run's id, as the logs have always been named).
fn local_time_stamp() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as libc::time_t)
        .unwrap_or(0);
    // SAFETY: localtime_r writes only into `tm`, which lives on this stack; `now` is a
    // valid time_t. A zeroed tm is a valid value of the plain C struct.
    let tm = unsafe {
        let mut tm: libc::tm = std::mem::zeroed();
        libc::localtime_r(&now, &mut tm);
        tm
    };
    format!(
        "{:04}{:02}{:02}_{:02}{:02}{:02}",
        tm.tm_year + 1900,
        tm.tm_mon + 1,
        tm.tm_mday,
        tm.tm_hour,
        tm.tm_min,
        tm.tm_sec
    )
}
