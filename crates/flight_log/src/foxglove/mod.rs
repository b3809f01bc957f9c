//! Foxglove's well-known message types, as the logger writes them beside the topics: camera
//! images, their annotations, every process's log lines, the payload as a point and the
//! tracking error, each on a channel of its own with the schema Foxglove's panels read
//! (`schemas/README.md` says where the definitions come from). Plain values in, JSON out.

mod annotations;
mod image;
mod log_line;

pub use annotations::{Circle, Color, ImageAnnotations, Label, PointsAnnotation, PointsKind};
pub use image::{downscale_rgb, ImageEncoder};
pub use log_line::{log_json, tracking_error_json};

use shared_types::WireField;

/// `foxglove.Point2`'s schema.
pub const POINT2_SCHEMA: &str = include_str!("../../schemas/foxglove.Point2.json");
/// `foxglove.CompressedImage`'s schema.
pub const COMPRESSED_IMAGE_SCHEMA: &str =
    include_str!("../../schemas/foxglove.CompressedImage.json");
/// `foxglove.ImageAnnotations`' schema.
pub const IMAGE_ANNOTATIONS_SCHEMA: &str =
    include_str!("../../schemas/foxglove.ImageAnnotations.json");
/// `foxglove.Log`'s schema.
pub const LOG_SCHEMA: &str = include_str!("../../schemas/foxglove.Log.json");
/// The tracking error's schema (ours: a plot channel).
pub const TRACKING_ERROR_SCHEMA: &str =
    include_str!("../../schemas/latent_flight.TrackingError.json");

/// A Foxglove channel of a log: its name, and its schema's name and text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FoxgloveChannel {
    /// Channel (topic) name in the log.
    pub topic: &'static str,
    /// Schema name, which Foxglove's panels recognise.
    pub schema_name: &'static str,
    /// JSON Schema text.
    pub schema: &'static str,
}

/// Camera frames, JPEG, at the logger's image rate and size.
pub const IMAGE_CHANNEL: FoxgloveChannel = FoxgloveChannel {
    topic: "foxglove/camera/image",
    schema_name: "foxglove.CompressedImage",
    schema: COMPRESSED_IMAGE_SCHEMA,
};
/// One set of annotations per logged image, with its timestamp.
pub const ANNOTATIONS_CHANNEL: FoxgloveChannel = FoxgloveChannel {
    topic: "foxglove/camera/annotations",
    schema_name: "foxglove.ImageAnnotations",
    schema: IMAGE_ANNOTATIONS_SCHEMA,
};
/// Every process's log lines.
pub const LOG_CHANNEL: FoxgloveChannel = FoxgloveChannel {
    topic: "foxglove/log",
    schema_name: "foxglove.Log",
    schema: LOG_SCHEMA,
};
/// The tracking error, once per tick with waypoints.
pub const TRACKING_ERROR_CHANNEL: FoxgloveChannel = FoxgloveChannel {
    topic: "foxglove/tracking_error",
    schema_name: "latent_flight.TrackingError",
    schema: TRACKING_ERROR_SCHEMA,
};

/// The channel of a topic's payload positions as `foxglove.Point2` (`<topic>/point2`).
pub fn point2_topic(topic: &str) -> String {
    format!("{topic}/point2")
}

/// Appends a `foxglove.Point2` message's JSON rendering.
pub fn point2_json(x: f32, y: f32, out: &mut String) {
    out.push_str("{\"x\":");
    x.write_json(out);
    out.push_str(",\"y\":");
    y.write_json(out);
    out.push('}');
}

/// Appends a Foxglove `time` (`{"sec":…,"nsec":…}`) of `ns` since the epoch.
pub fn time_json(ns: u64, out: &mut String) {
    use std::fmt::Write as _;
    let _ = write!(
        out,
        "{{\"sec\":{},\"nsec\":{}}}",
        ns / 1_000_000_000,
        ns % 1_000_000_000
    );
}
