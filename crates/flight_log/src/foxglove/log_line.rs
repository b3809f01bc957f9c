//! `foxglove.Log` from a [`LogLine`], and the tracking-error plot channel.

use std::fmt::Write as _;

use shared_types::{write_json_string, LogLine, WireField};

use super::time_json;

/// Appends `line` as a `foxglove.Log` message (timestamp: when it was logged, wall clock).
pub fn log_json(line: &LogLine, out: &mut String) {
    out.push_str("{\"timestamp\":");
    time_json(line.realtime_ns, out);
    let _ = write!(out, ",\"level\":{},\"message\":", line.level);
    write_json_string(line.message.as_str(), out);
    out.push_str(",\"name\":");
    write_json_string(line.process.as_str(), out);
    out.push_str(",\"file\":");
    write_json_string(line.file.as_str(), out);
    let _ = write!(out, ",\"line\":{}}}", line.line);
}

/// Appends a tracking error of `error_px` at tick `step`, stamped `stamp_ns` (wall clock).
pub fn tracking_error_json(stamp_ns: u64, step: u64, error_px: f64, out: &mut String) {
    out.push_str("{\"timestamp\":");
    time_json(stamp_ns, out);
    let _ = write!(out, ",\"step\":{step},\"error_px\":");
    error_px.write_json(out);
    out.push('}');
}
