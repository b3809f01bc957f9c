//! [`FrameHeader`] and the camera-frame service: raw images over shared memory, from the
//! simulator's "pixels" mode (or any frame producer) to the camera tracker. Frames are bulk
//! data, not messages: they are not in the topic table and the logger does not record them.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

/// Service name of the camera frames (iceoryx2 publish-subscribe of `[u8]` with a
/// [`FrameHeader`] user header; the event service of the same name wakes subscribers).
pub const CAMERA_FRAMES: &str = "latent_flight/camera_frames";

/// Largest frame payload: 640 × 480 RGB8.
pub const MAX_FRAME_BYTES: usize = 640 * 480 * 3;

/// Frames a subscriber buffers (a slow tracker drops the oldest).
pub const FRAME_BUFFER: usize = 4;

wire_enum! {
    /// Pixel layout of a frame.
    pub enum PixelFormat {
        /// Packed 8-bit R, G, B, top row first.
        Rgb8 = 0,
    }
}

wire_struct! {
    /// What a camera frame's bytes are: size, layout and capture time.
    #[type_name("latent_flight::FrameHeader::v1")]
    pub message struct FrameHeader {
        /// Common header; `stamp_ns` is the capture time, `step` its tick.
        pub header: Header [""],
        /// Frame counter of the camera.
        pub frame_seq: u64 [""],
        /// Width.
        pub width_px: u32 ["px"],
        /// Height.
        pub height_px: u32 ["px"],
        /// Pixel layout, a `PixelFormat` (0 RGB8).
        pub format: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 7] [""],
    }
}
