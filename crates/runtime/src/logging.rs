//! Text logging for events (start, stop, faults) through `tracing`; data goes to mcap.

use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

/// Sends `tracing` events to stderr, filtered by `RUST_LOG` (default `info`), and the same
/// events to the bus once the process has started forwarding them
/// ([`crate::log_forward::start_forwarding`]). Safe to call more than once.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false);
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(stderr)
        .with(crate::log_forward::BusLogLayer)
        .try_init();
}
