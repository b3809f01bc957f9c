//! The launcher of a mission's process set, as a library (the `launch` binary is its thin
//! shell; the harness's runs use the same [`ProcessSet`](process_set::ProcessSet) and
//! [`supervise`](supervise::supervise)):
//!
//! - [`run_plan`]: what a run is — the mission's `[launch]`, the binaries, a bus prefix and a
//!   log of its own, every section checked against the processes there are;
//! - [`model_prep`]: the mission's `[model]`, trained on first use when it says so;
//! - [`process_set`]: the processes, each in a process group of its own, their output kept;
//! - [`supervise`]: starting them in order (the logger first, waited for), the restart
//!   policies, the end of the run (deadline, signal, a process ending) and the ordered stop;
//! - [`child`]: a child that never outlives its owner;
//! - [`terminal`]: the terminal handed to the process that reads keys (teleop).
#![warn(missing_docs)]

pub mod child;
pub mod model_prep;
pub mod process_set;
pub mod run_plan;
pub mod supervise;
pub mod terminal;

/// The process that records the run: started first and waited for (its log file appears
/// once it has subscribed to every topic), given `--output`, stopped last by default.
pub const LOGGER: &str = "logger";

/// A run could not be planned or carried out (not a process's failure, which the run's
/// outcome holds).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LaunchError {
    /// The mission file is unreadable or invalid.
    #[error(transparent)]
    Config(#[from] runtime::config::ConfigError),
    /// A process of `[launch] processes` has no binary.
    #[error("process '{name}' is not built in {dir} (cargo build --release --workspace --bins)")]
    NotBuilt {
        /// The process.
        name: String,
        /// Where it was looked for.
        dir: std::path::PathBuf,
    },
    /// A process could not be started.
    #[error("starting {name}: {source}")]
    Spawn {
        /// The process.
        name: String,
        /// Why.
        source: std::io::Error,
    },
    /// The logger never opened its log.
    #[error("the logger did not open its log {log} within {timeout_s} s")]
    NoLog {
        /// The log it was to write.
        log: std::path::PathBuf,
        /// How long it was given.
        timeout_s: u64,
    },
    /// The mission's model is missing and could not be made.
    #[error("model {path}: {message}")]
    Model {
        /// The model file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
