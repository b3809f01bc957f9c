//! [`Shutdown`]: one shared flag set by SIGINT or SIGTERM.
//!
//! iceoryx2's own termination handling would swallow SIGINT before a `ctrlc` handler runs
//! (DESIGN.md §2), so every node and WaitSet is created with iceoryx2's signal handling
//! disabled and `ctrlc` (feature `termination`: SIGINT, SIGTERM, SIGHUP) owns the signals.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::ShutdownError;

/// Set once a shutdown is requested; cheap to clone and poll.
#[derive(Debug, Clone, Default)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
}

impl Shutdown {
    /// Installs the process's SIGINT/SIGTERM handler. Call once per process.
    pub fn install() -> Result<Self, ShutdownError> {
        let shutdown = Self::manual();
        let flag = shutdown.flag.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))?;
        Ok(shutdown)
    }

    /// A flag that only [`Shutdown::request`] sets (tests, in-process use).
    pub fn manual() -> Self {
        Self::default()
    }

    /// Whether shutdown was requested.
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }

    /// Requests shutdown.
    pub fn request(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }
}
