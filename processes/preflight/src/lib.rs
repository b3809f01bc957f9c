//! `preflight`: for a mission, everything a real flight needs, checked before take-off and
//! printed as a checklist with a verdict per item: the Tello answers `command`, its battery
//! is at the mission's minimum or more, its state packets come at about 10 Hz, the camera
//! opens and delivers frames at its configured rate, the tracker holds a stable track of
//! the payload, the model loads in the planner and the estimator as configured, the
//! iceoryx2 bus works, and the log directory is writable with room. Each item is checked
//! through the code the processes themselves run (the link's client, the tracker's
//! observer, the planner's and estimator's constructors). `main` prints; exit 0 only when
//! every needed item passed.
#![warn(missing_docs)]

mod bus_check;
mod camera;
mod checklist;
mod disk;
mod drone;
mod model;
mod preflight_config;

pub use bus_check::check_bus;
pub use camera::check_camera;
pub use checklist::{Check, Checklist, Verdict};
pub use disk::check_log_dir;
pub use drone::check_drone;
pub use model::check_model;
pub use preflight_config::PreflightConfig;

use runtime::config::MissionFile;
use runtime::BusConfig;

/// Every item `mission` needs, its process set deciding which: the drone's for a link, the
/// camera's for a tracker, the model's for a planner or estimator, the log directory's for
/// a logger, the bus always. `bus` is the mission's, with the prefix whose shared frames a
/// `source = shm` camera reads.
pub fn check(mission: &MissionFile, bus: &BusConfig) -> anyhow::Result<Checklist> {
    let launch = mission.launch()?;
    let cfg = PreflightConfig::from_mission(mission)?;
    let has = |p: &str| launch.processes.iter().any(|q| q == p);
    let mut list = Checklist::default();
    if has("tello_link") {
        let link = tello_link::LinkConfig::from_mission(mission)?;
        list.extend(check_drone(&link, &cfg));
    }
    if has("camera_tracker") {
        let tracker = camera_tracker::config::TrackerProcessConfig::from_mission(mission)?;
        let period_ns = mission.clock()?.period_ns();
        list.extend(check_camera(&tracker, bus, period_ns, &cfg));
    }
    list.extend([check_model(mission, &launch.processes, launch.seed)]);
    list.extend([check_bus(bus)]);
    if has("logger") {
        let logger = logger::run::LoggerConfig::from_mission(mission)?;
        list.extend([check_log_dir(&logger.dir, cfg.min_free_mb)]);
    }
    Ok(list)
}
