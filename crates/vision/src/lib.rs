//! The camera tracker's algorithms on RGB8 frames (no I/O beyond reading frame files): the
//! real rig's pipeline (DESIGN.md §2) of HSV in-range, erode/dilate, largest blob, centroid
//! and area, the gating that makes a track stable, held or lost, and the check that the
//! camera has not frozen; the frame sources (files, MJPEG, a V4L2 webcam with its format
//! and rate negotiated).
#![warn(missing_docs)]

mod calibrate;
mod camera_mode;
mod components;
mod gate;
mod hsv;
mod mjpeg;
mod morphology;
mod repeat;
mod source;
mod tracker;
#[cfg(feature = "v4l2")]
mod v4l2;

pub use calibrate::{hsv_of, propose, CalibrateError, Proposal, Region};
pub use camera_mode::{choose_mode, describe, ChosenMode, FormatChoice, OfferedMode, PixelCoding};
pub use components::{largest_component, Component, Components};
pub use gate::{GateConfig, TrackGate, Tracked};
pub use hsv::{hsv_mask, HsvRange};
pub use mjpeg::{JpegDecoder, MjpegReplay};
pub use morphology::{erode_3x3, open_3x3};
pub use repeat::RepeatedFrames;
pub use source::{FrameSource, RawReplay, SourceError, VideoFrame, Y4mReplay};
pub use tracker::{BlobTracker, Detection, TrackerConfig};
#[cfg(feature = "v4l2")]
pub use v4l2::V4l2Camera;
