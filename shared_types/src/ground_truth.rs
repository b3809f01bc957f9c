//! [`SimGroundTruth`]: the simulator's true state, for evaluation only (never a controller input).

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_struct! {
    /// True drone and payload state and the true latent label, published by the simulator.
    #[type_name("latent_flight::SimGroundTruth::v3")]
    pub message struct SimGroundTruth {
        /// Common header.
        pub header: Header [""],
        /// Drone position in the world frame (x right, y away from the camera, z up).
        pub drone_pos_m: [f32; 3] ["m"],
        /// Drone velocity.
        pub drone_vel_mps: [f32; 3] ["m/s"],
        /// Payload position.
        pub payload_pos_m: [f32; 3] ["m"],
        /// Payload velocity.
        pub payload_vel_mps: [f32; 3] ["m/s"],
        /// String length (0 with no payload attached).
        pub string_length_m: f32 ["m"],
        /// Payload mass.
        pub payload_mass_kg: f32 ["kg"],
        /// True latent value per dimension (the label the model was trained with).
        pub latent: [f32; crate::MAX_LATENT_DIMS] [""],
        /// Noise-free projected payload u.
        pub payload_u_px: f32 ["px"],
        /// Noise-free projected payload v.
        pub payload_v_px: f32 ["px"],
        /// Noise-free blob area.
        pub payload_area_px: f32 ["px^2"],
        /// Velocity command the drone flies (normalised vx, vy, vz; zero when hovering).
        pub command: [f32; 3] ["1"],
        /// The wind on the drone (horizontal gusts): a disturbance no command changes, the
        /// same on every flight of one seed.
        pub wind_mps: [f32; 3] ["m/s"],
        /// The onboard velocity estimate's drift (what the Tello's loop mistakes for motion):
        /// the same on every flight of one seed.
        pub velocity_bias_mps: [f32; 3] ["m/s"],
        /// Latent dimensions in use.
        pub latent_dims: u8 [""],
        /// 1 when a payload hangs from the drone.
        pub payload_attached: u8 [""],
        /// 1 when the drone hovers because no valid command is in force (the failsafe).
        pub hovering: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 5] [""],
    }
}
