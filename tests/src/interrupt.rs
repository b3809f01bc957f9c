//! Ctrl-C for the experiment drivers: a flag their worker pools read, so that no new flight
//! starts and the flights under way land and are recorded (their processes run in groups
//! of their own, so the terminal's signal does not cut them).

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the handler (once a process); returns the flag it sets. `driver` names the
/// program in the message it prints.
pub fn stop_on_ctrl_c(driver: &'static str) -> Result<&'static AtomicBool, ctrlc::Error> {
    ctrlc::set_handler(move || {
        eprintln!("{driver}: stopping after the flights under way");
        STOP.store(true, Ordering::SeqCst);
    })?;
    Ok(&STOP)
}
