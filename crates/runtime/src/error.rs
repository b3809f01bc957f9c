//! Error types of the runtime, one per operation.

use std::path::PathBuf;

/// Boxed error from iceoryx2 (its error types differ per call but all are `Error`).
pub type Ipc = Box<dyn std::error::Error + Send + Sync>;

/// Opening the bus or one of its ports failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BusError {
    /// The service-name prefix is not a valid file-name part.
    #[error("invalid bus prefix {prefix:?}: use letters, digits, '_' and '-' only")]
    InvalidPrefix {
        /// The rejected prefix.
        prefix: String,
    },
    /// The node name is not valid for iceoryx2.
    #[error("invalid node name {name:?}")]
    InvalidNodeName {
        /// The rejected name.
        name: String,
    },
    /// The iceoryx2 config file could not be loaded.
    #[error("loading iceoryx2 config {path}: {source}")]
    Iceoryx2Config {
        /// The file.
        path: PathBuf,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Creating the iceoryx2 node failed.
    #[error("creating node {name:?}: {source}")]
    Node {
        /// Node name.
        name: String,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Opening or creating a service failed (often: a process of another build with a
    /// different message layout holds the service).
    #[error("opening service {topic}: {source}")]
    Service {
        /// Service name.
        topic: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Creating a publisher, subscriber, notifier or listener failed.
    #[error("creating {port} port on {topic}: {source}")]
    Port {
        /// Service name.
        topic: &'static str,
        /// Which kind of port.
        port: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// A publisher's send ledger could not be created.
    #[error("creating the send ledger of {topic} in /dev/shm: {source}")]
    Ledger {
        /// The topic.
        topic: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// Listing the nodes (for dead-node detection) failed.
    #[error("listing nodes: {source}")]
    NodeList {
        /// What iceoryx2 reported.
        source: Ipc,
    },
}

/// Sending a message failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SendError {
    /// No shared-memory sample could be loaned (all in use).
    #[error("loaning a sample on {topic}: {source}")]
    Loan {
        /// Service name.
        topic: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Delivering the sample failed.
    #[error("sending on {topic}: {source}")]
    Send {
        /// Service name.
        topic: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Waking the subscribers failed.
    #[error("notifying subscribers of {topic}: {source}")]
    Notify {
        /// Service name.
        topic: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
}

/// Receiving messages failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReceiveError {
    /// Taking a sample from the connection failed.
    #[error("receiving on {topic}: {source}")]
    Receive {
        /// Service name.
        topic: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Waiting for the wake-up event failed.
    #[error("waiting for events on {topic}: {source}")]
    Wait {
        /// Service name.
        topic: &'static str,
        /// What iceoryx2 reported.
        source: Ipc,
    },
}

/// Running an event loop failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoopError {
    /// Creating the WaitSet or attaching an input, deadline or interval failed.
    #[error("setting up the wait set: {source}")]
    Setup {
        /// What iceoryx2 reported.
        source: Ipc,
    },
    /// Waiting failed.
    #[error("waiting on the wait set: {source}")]
    Wait {
        /// What iceoryx2 reported.
        source: Ipc,
    },
}

/// Installing the signal handler failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ShutdownError {
    /// `ctrlc` could not install its handler (one was already installed in this process).
    #[error("installing the SIGINT/SIGTERM handler: {0}")]
    Install(#[from] ctrlc::Error),
}

pub(crate) fn ipc<E: std::error::Error + Send + Sync + 'static>(e: E) -> Ipc {
    Box::new(e)
}
