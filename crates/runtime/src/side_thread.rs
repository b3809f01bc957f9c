//! [`SideSlot`]: the one helper thread of a kind a process runs beside its work (log
//! forwarding, clock following), each with a node of its own, told to stop and joined as
//! the process ends so that its node closes.

use std::sync::{Mutex, MutexGuard};
use std::thread::JoinHandle;

use crossbeam_channel::{bounded, Receiver, Sender};

/// A running helper: its stop signal and its thread.
struct SideThread {
    stop: Sender<()>,
    thread: JoinHandle<()>,
}

/// Holds at most one helper of a kind, process-wide.
pub(crate) struct SideSlot(Mutex<Option<SideThread>>);

/// A slot taken: nothing runs in it yet, and nothing else can start one meanwhile.
pub(crate) struct Vacant<'a>(MutexGuard<'a, Option<SideThread>>);

impl SideSlot {
    /// An empty slot (for a `static`).
    pub(crate) const fn new() -> Self {
        Self(Mutex::new(None))
    }

    /// The slot, if no helper runs in it (a second start does nothing).
    pub(crate) fn vacant(&self) -> Option<Vacant<'_>> {
        let guard = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        guard.is_none().then_some(Vacant(guard))
    }

    /// Tells the helper to stop and waits for it.
    pub(crate) fn stop(&self) {
        let taken = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        if let Some(t) = taken {
            let _ = t.stop.send(());
            let _ = t.thread.join();
        }
    }
}

impl Vacant<'_> {
    /// Spawns the helper `name`; `body` gets the receiver its stop signal comes on.
    pub(crate) fn spawn(
        mut self,
        name: &str,
        body: impl FnOnce(Receiver<()>) + Send + 'static,
    ) -> std::io::Result<()> {
        let (stop, stopped) = bounded(1);
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || body(stopped))?;
        *self.0 = Some(SideThread { stop, thread });
        Ok(())
    }
}
