//! [`DroneTelemetry`]: the drone's own state report (Tello state packets, or the simulator).

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// State of the link to the drone.
    pub enum LinkState {
        /// No link yet.
        Disconnected = 0,
        /// SDK handshake (`command`) in progress.
        Handshaking = 1,
        /// Handshake done, state packets arriving.
        Connected = 2,
        /// State packets stopped arriving.
        Lost = 3,
    }
}

wire_enum! {
    /// Flight phase as far as the link knows.
    pub enum FlightState {
        /// On the ground, motors off.
        Landed = 0,
        /// Take-off in progress.
        TakingOff = 1,
        /// Airborne and accepting velocity commands.
        Flying = 2,
        /// Landing in progress.
        Landing = 3,
        /// Motors stopped by an emergency command.
        Emergency = 4,
    }
}

wire_struct! {
    /// The drone's attitude, velocity, height and battery, as reported by the drone.
    #[type_name("latent_flight::DroneTelemetry::v1")]
    pub message struct DroneTelemetry {
        /// Common header.
        pub header: Header [""],
        /// Roll angle.
        pub roll_deg: f32 ["deg"],
        /// Pitch angle.
        pub pitch_deg: f32 ["deg"],
        /// Yaw angle.
        pub yaw_deg: f32 ["deg"],
        /// Velocity along the drone's x axis.
        pub vx_mps: f32 ["m/s"],
        /// Velocity along the drone's y axis.
        pub vy_mps: f32 ["m/s"],
        /// Velocity along the drone's z axis.
        pub vz_mps: f32 ["m/s"],
        /// Acceleration along x.
        pub ax_mps2: f32 ["m/s^2"],
        /// Acceleration along y.
        pub ay_mps2: f32 ["m/s^2"],
        /// Acceleration along z.
        pub az_mps2: f32 ["m/s^2"],
        /// Height above take-off point.
        pub height_m: f32 ["m"],
        /// Time-of-flight distance sensor reading (to the floor).
        pub tof_m: f32 ["m"],
        /// Barometric altitude.
        pub baro_m: f32 ["m"],
        /// Highest motor/board temperature.
        pub temp_c: f32 ["degC"],
        /// Motor-on time.
        pub flight_time_s: f32 ["s"],
        /// Battery charge.
        pub battery_pct: f32 ["%"],
        /// State packets received since the link started.
        pub state_packets: u32 [""],
        /// Link state, a `LinkState` (0 disconnected, 1 handshaking, 2 connected, 3 lost).
        pub link_state: u8 [""],
        /// Flight state, a `FlightState` (0 landed, 1 taking off, 2 flying, 3 landing, 4 emergency).
        pub flight_state: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 6] [""],
    }
}

impl DroneTelemetry {
    /// The decoded link state.
    pub fn link(&self) -> Option<LinkState> {
        LinkState::from_wire(self.link_state)
    }

    /// The decoded flight state.
    pub fn flight(&self) -> Option<FlightState> {
        FlightState::from_wire(self.flight_state)
    }
}
