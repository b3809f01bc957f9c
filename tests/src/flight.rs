//! One lockstep flight of a mission's process set, for the experiment drivers
//! ([`crate::calibrate`]): the mission derived with a patch, the processes spawned on their
//! own prefix, the flight flown to its end, everything stopped as the launcher stops it (its
//! supervisor), and
//! `analyze --json` of the log.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use launch::process_set::ProcessSet;
use launch::supervise::{supervise, End, Until};

use crate::mission_patch::{toml_path, write_patched};
use crate::{DomainGuard, HarnessError};

fn err(what: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{what}: {e}"))
}

/// `analyze --json` of a log: its last line, parsed.
pub fn analyze(bin: &Path, log: &Path) -> Result<serde_json::Value, HarnessError> {
    let out = Command::new(bin.join("analyze"))
        .arg("--json")
        .arg(log)
        .output()
        .map_err(|e| err("analyze", e))?;
    if !out.status.success() {
        return Err(HarnessError(format!(
            "analyze {}: {}",
            log.display(),
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    serde_json::from_str(line).map_err(|e| err("analyze output", e))
}

/// What a flight gave.
#[derive(Debug, Clone)]
pub struct Flown {
    /// `analyze --json` of its log.
    pub analysis: serde_json::Value,
    /// The log.
    pub log: PathBuf,
}

/// How long a process of an experiment's flight waits for its input before it goes on
/// without it (and counts a missed deadline). Longer than a mission's 2 s: a flight that
/// goes on without an input is no longer the deterministic lockstep flight, and a loaded
/// machine (two flights at once, the estimator niced) can starve a process for seconds.
pub const LOCKSTEP_TIMEOUT_S: f64 = 30.0;

/// Flies `mission` with `patch` merged over it in lockstep for `sim_s` seconds, its files
/// (mission, log, stderr) in `dir`; fails naming the process that did not exit cleanly.
pub fn fly_lockstep(
    mission: &Path,
    patch: &str,
    sim_s: f64,
    dir: &Path,
    bin: &Path,
) -> Result<Flown, HarnessError> {
    let domain = DomainGuard::new("flight");
    std::fs::create_dir_all(dir).map_err(|e| err(&dir.display().to_string(), e))?;
    let derived = dir.join("mission.toml");
    let patch = format!(
        "{patch}\n[bus]\nprefix = \"{}\"\n\n[logger]\ndir = {}\n\n[clock]\nmode = \"lockstep\"\n\
         lockstep_timeout_s = {LOCKSTEP_TIMEOUT_S}\n\n[sim_world]\nduration_s = {sim_s}\n",
        domain.prefix(),
        toml_path(dir),
    );
    write_patched(mission, &patch, &derived)?;
    let launch = runtime::config::MissionFile::load(&derived)
        .and_then(|m| m.launch())
        .map_err(|e| err("the derived mission", e))?;
    let mut set = ProcessSet::new(&derived, domain.prefix(), dir, bin, &[]);
    // As the launcher runs it: the flight ends when the simulator ends it; a limit in case
    // it never does.
    let limit = Duration::from_secs_f64(sim_s * 4.0 + 60.0);
    let until = Until {
        deadline: Some(limit),
        shutdown: runtime::Shutdown::manual(),
    };
    let run = supervise(&mut set, &launch, &until, &mut |_| {})
        .map_err(|e| err(&dir.display().to_string(), e))?;
    let _ = runtime::close_domain(&runtime::BusConfig::with_prefix(domain.prefix()));
    if run.end == End::Deadline {
        return Err(HarnessError(format!(
            "{}: sim_world did not finish its {sim_s} s flight in {limit:?}",
            dir.display()
        )));
    }
    if !run.clean() {
        return Err(HarnessError(format!(
            "{}: not a clean flight: {}; see the .stderr files there",
            dir.display(),
            run.failures.join(", ")
        )));
    }
    let log = set
        .logs
        .first()
        .cloned()
        .ok_or_else(|| HarnessError("no logger in the process set".into()))?;
    Ok(Flown {
        analysis: analyze(bin, &log)?,
        log,
    })
}
