//! [`PayloadObservation`]: the payload as the camera tracker (or the simulator) sees it.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// State of the camera track of the payload blob.
    pub enum TrackState {
        /// No blob found.
        None = 0,
        /// A blob is seen but has not been consistent for long enough.
        Acquiring = 1,
        /// Consistent for the configured number of frames: usable for control.
        Stable = 2,
        /// Briefly lost; the last stable position is held.
        Held = 3,
    }
}

wire_struct! {
    /// The payload's pixel centre and blob area in the external camera (640×480).
    #[type_name("latent_flight::PayloadObservation::v1")]
    pub message struct PayloadObservation {
        /// Common header.
        pub header: Header [""],
        /// Camera frame sequence number the observation was measured in.
        pub frame_seq: u64 [""],
        /// Capture time of that frame.
        pub frame_stamp_ns: u64 ["ns"],
        /// Horizontal pixel coordinate of the blob centroid (0 = left edge).
        pub u_px: f32 ["px"],
        /// Vertical pixel coordinate of the blob centroid (0 = top edge).
        pub v_px: f32 ["px"],
        /// Blob area.
        pub area_px: f32 ["px^2"],
        /// Track state, a `TrackState` (0 none, 1 acquiring, 2 stable, 3 held).
        pub track_state: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 3] [""],
    }
}

impl PayloadObservation {
    /// The decoded track state (`None` if the byte is not a known state).
    pub fn track(&self) -> Option<TrackState> {
        TrackState::from_wire(self.track_state)
    }

    /// Whether the payload's position is usable: tracked now, or held through a short gap
    /// (what the estimator learns from and the planner plans from).
    pub fn is_tracked(&self) -> bool {
        matches!(self.track(), Some(TrackState::Stable | TrackState::Held))
    }

    /// Whether it is a picture of `now_ns` for a real-time tick: stamped at most one control
    /// period (`period_ns`) before (a 30 Hz camera's newest frame is tens of ms old; a dead
    /// camera's is older within two ticks).
    pub fn is_fresh_at(&self, now_ns: u64, period_ns: u64) -> bool {
        now_ns.saturating_sub(self.header.stamp_ns) <= period_ns
    }
}
