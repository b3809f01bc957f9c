//! The wire contract of latent-flight, and nothing else.
//!
//! Every message the processes exchange over iceoryx2 is defined here once, as a `#[repr(C)]`,
//! `ZeroCopySend` struct with a versioned type name, fixed size and no pointers. Each starts
//! with a [`Header`] (control tick, stamp, per-publisher sequence number) and describes its own
//! fields ([`FieldDesc`]: name, unit, offset, type) from the same definition, so the logger
//! renders JSON and JSON Schema without a second copy of the layout. The [`topics`] table
//! names every service with its type, rate and deadline.
//!
//! Messages: [`PayloadObservation`], [`DroneTelemetry`], [`VelocityCommand`],
//! [`LatentEstimate`], [`PlanDiagnostics`], [`Waypoints`], [`TaskEvent`], [`Health`],
//! [`SimGroundTruth`], [`QuadcopterSample`], [`LogLine`]. Velocities in [`VelocityCommand`] are normalised to −1..1; everything
//! else carries its unit in its name (`u_px`, `area_px`, `stamp_ns`, `vx_mps`).
#![warn(missing_docs)]

#[macro_use]
mod wire_enum;
#[macro_use]
mod wire_struct;

mod clock_sync;
mod command;
mod field;
mod frame;
mod ground_truth;
mod health;
mod latent;
mod log_line;
mod message;
mod observation;
mod plan;
mod quadcopter;
mod task;
mod telemetry;
mod text;
pub mod topics;

pub use clock_sync::{ClockOffset, ClockProbe, ClockReply};
pub use command::{CommandSource, VelocityCommand, NO_FRAME};
pub use field::{write_json_schema, write_json_string, FieldDesc, FieldType, Scalar, WireField};
pub use frame::{FrameHeader, PixelFormat, CAMERA_FRAMES, FRAME_BUFFER, MAX_FRAME_BYTES};
pub use ground_truth::SimGroundTruth;
pub use health::{Health, ProcessState};
pub use latent::{LatentEstimate, MAX_LATENT_DIMS};
pub use log_line::{LogLevel, LogLine};
pub use message::{Header, WireMessage};
pub use observation::{PayloadObservation, TrackState};
pub use plan::{PlanDiagnostics, Waypoints, MAX_HORIZON, MAX_PATH_POINTS};
pub use quadcopter::QuadcopterSample;
pub use task::{TaskEvent, TaskEventKind};
pub use telemetry::{DroneTelemetry, FlightState, LinkState};
pub use text::{Text256, Text32, Text64};
pub use topics::{Topic, TopicInfo, TopicVisitor};

/// Control period of the whole pipeline.
pub const CONTROL_PERIOD_NS: u64 = 250_000_000;
/// Camera image width.
pub const IMAGE_WIDTH_PX: u32 = 640;
/// Camera image height.
pub const IMAGE_HEIGHT_PX: u32 = 480;
/// Camera image (width, height) in pixels, as floats: observations are in these pixels on
/// the wire; the models see them normalised by it (`mbrl::model::history::normalise_obs`).
pub const IMAGE_SIZE_PX: (f32, f32) = (IMAGE_WIDTH_PX as f32, IMAGE_HEIGHT_PX as f32);
