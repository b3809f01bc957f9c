//! The latent-flight log format, written by the logger (and later by data collection) and
//! read by `logger info`, training and analysis. No IPC here: plain values in, files out.
//!
//! A log is one `.mcap` file per run: one channel per topic of [`shared_types::topics`]
//! (topic = service name, `json` messages, a `jsonschema` schema generated from the wire
//! struct's field table), log time = receive time (`CLOCK_REALTIME` ns, so Foxglove shows
//! wall time), publish time = the message's `header.stamp_ns`, zstd chunks, and a `run`
//! metadata record (config, seed, `git describe`, ...). Beside the topics, the logger writes
//! Foxglove's well-known types on channels of their own ([`foxglove`]): camera images and
//! their annotations, every process's log lines, the payload as `foxglove.Point2`.
//!
//! Main types: [`LogWriter`], [`LogSummary`] (what `mcap info` shows) and [`read_log`].
#![warn(missing_docs)]

mod copy;
pub mod dataset_record;
mod error;
pub mod foxglove;
mod reader;
mod record_check;
mod writer;

pub use copy::{copy_with_metadata, CopySummary};
pub use dataset_record::DATASET_METADATA;
pub use error::LogError;
pub use foxglove::{point2_json, POINT2_SCHEMA};
pub use reader::{read_log, read_log_bytes, ChannelSummary, LogMessage, LogSummary};
pub use writer::{ChannelId, ChannelInfo, LogWriter, RunMetadata};

/// Name of the metadata record that describes the run.
pub const RUN_METADATA: &str = "run";
/// Name of the metadata record the logger writes last: per topic, the messages sent while
/// the log recorded that it does not hold (each publisher instance's send ledger against
/// what arrived, or its gaps in `Header::seq` counted from 0), and the keys below.
pub const LOSS_METADATA: &str = "loss";
/// Key of [`LOSS_METADATA`]: every topic's loss together.
pub const LOSS_TOTAL: &str = "total";
/// Key of [`LOSS_METADATA`]: publisher instances that sent but were never heard (they lived
/// and ended while the logger could not read).
pub const LOSS_UNHEARD_PUBLISHERS: &str = "unheard_publishers";
/// Key of [`LOSS_METADATA`]: the messages of those instances (part of the total).
pub const LOSS_UNHEARD_MESSAGES: &str = "unheard_messages";
/// Key of [`LOSS_METADATA`]: messages received but dropped because the log's writer was
/// behind (the disk did not keep up; part of the total).
pub const LOSS_NOT_LOGGED: &str = "not_logged";

/// Channel-name prefix of a what-if log's replayed topics (`replay --out`): the log holds
/// the recorded flight and, on `whatif/latent_flight/velocity_command` and so on, what the
/// estimator and planner of another mission answered to the same recorded inputs.
pub const WHATIF_PREFIX: &str = "whatif/";
/// The topics a what-if log holds twice: the estimator's and the planner's outputs.
pub const WHATIF_TOPICS: [&str; 4] = [
    shared_types::topics::LATENT_ESTIMATE.info.name,
    shared_types::topics::VELOCITY_COMMAND.info.name,
    shared_types::topics::WAYPOINTS.info.name,
    shared_types::topics::PLAN_DIAGNOSTICS.info.name,
];
/// Name of a what-if log's metadata record: the log replayed, the mission replayed with.
pub const WHATIF_METADATA: &str = "whatif";

/// mcap schema name of a wire type: `latent_flight::PayloadObservation::v1` becomes
/// `latent_flight.PayloadObservation` (dotted, as Foxglove expects; the version stays in the
/// schema's title).
pub fn schema_name(type_name: &str) -> String {
    let mut parts: Vec<&str> = type_name.split("::").collect();
    if parts.len() > 2 && parts.last().is_some_and(|v| v.starts_with('v')) {
        parts.pop();
    }
    parts.join(".")
}
