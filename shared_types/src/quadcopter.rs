//! [`QuadcopterSample`]: one control step of the report's 12-D quadcopter experiment.

use iceoryx2::prelude::ZeroCopySend;

use crate::message::Header;

wire_struct! {
    /// The 12-D state of the simulated quadcopter before a step, the action applied during
    /// it, and the payload configuration (simulation only).
    #[type_name("latent_flight::QuadcopterSample::v1")]
    pub message struct QuadcopterSample {
        /// Common header; `step` counts control steps.
        pub header: Header [""],
        /// Position (x, y, z up).
        pub pos_m: [f32; 3] ["m"],
        /// Velocity.
        pub vel_mps: [f32; 3] ["m/s"],
        /// Roll, pitch, yaw.
        pub euler_rad: [f32; 3] ["rad"],
        /// Body rates p, q, r.
        pub rates_rad_s: [f32; 3] ["rad/s"],
        /// Action: roll and pitch set-points (rad) and yaw-rate set-point (rad/s).
        pub action: [f32; 3] ["rad, rad, rad/s"],
        /// Extra payload mass.
        pub payload_mass_kg: f32 ["kg"],
        /// The latent label of the configuration.
        pub latent: [f32; crate::MAX_LATENT_DIMS] [""],
    }
}
