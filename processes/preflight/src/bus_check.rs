//! The bus's item: the mission's iceoryx2 configuration opens a node, and a message
//! published on it arrives, on a prefix of its own (nothing of a flight is disturbed), whose
//! files are removed after.

use std::time::{Duration, Instant};

use runtime::BusConfig;
use shared_types::topics::HEALTH;
use shared_types::Health;

use crate::checklist::Check;

const BUS: &str = "iceoryx2 bus usable";

/// The bus's item for the mission's `[bus]`.
pub fn check_bus(mission_bus: &BusConfig) -> Check {
    let mut cfg = mission_bus.clone();
    cfg.prefix = format!("{}preflight{}_", mission_bus.prefix, std::process::id());
    let result = round_trip(&cfg);
    let _ = runtime::close_domain(&cfg);
    let config = cfg.iceoryx2_config.as_ref().map_or_else(
        || "iceoryx2's defaults".to_owned(),
        |p| p.display().to_string(),
    );
    match result {
        Ok(took) => Check::pass(
            BUS,
            format!("a message went through in {took:?} ({config})"),
        ),
        Err(e) => Check::fail(
            BUS,
            format!("{e} (config {config}): is /dev/shm writable and not full?"),
        ),
    }
}

/// Publishes one message and waits for it; how long it took.
fn round_trip(cfg: &BusConfig) -> Result<Duration, String> {
    let bus = runtime::Bus::open(cfg, "preflight").map_err(|e| e.to_string())?;
    let subscriber = bus.subscriber(HEALTH, 4).map_err(|e| e.to_string())?;
    let mut publisher = bus.publisher(HEALTH).map_err(|e| e.to_string())?;
    let start = Instant::now();
    publisher
        .send(Health::default())
        .map_err(|e| e.to_string())?;
    while start.elapsed() < Duration::from_secs(2) {
        let mut got = false;
        subscriber
            .drain(|_| got = true)
            .map_err(|e| e.to_string())?;
        if got {
            return Ok(start.elapsed());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err("a message published was not received within 2 s".to_owned())
}
