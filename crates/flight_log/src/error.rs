//! [`LogError`].

use std::path::PathBuf;

/// Writing or reading a log failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// Creating, writing or reading the file failed.
    #[error("log {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The mcap writer or reader reported an error.
    #[error("log {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What the mcap crate reported.
        source: mcap::McapError,
    },
    /// The file is not an mcap file at all.
    #[error("log {path}: not an mcap file ({reason})")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A camera image could not be encoded for the log.
    #[error("encoding a camera image: {0}")]
    Image(String),
}
