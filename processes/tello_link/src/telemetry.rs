//! Tello state packets → `DroneTelemetry`.

use shared_types::{DroneTelemetry, FlightState, LinkState};
use tello_protocol::TelloState;

/// Standard gravity, for the state packet's accelerations in milli-g.
const G_MPS2: f32 = 9.80665;

/// The telemetry message of one state packet (SI units; velocities are dm/s on the wire).
pub fn from_state(s: &TelloState, link: LinkState, flight: FlightState) -> DroneTelemetry {
    DroneTelemetry {
        roll_deg: s.roll_deg as f32,
        pitch_deg: s.pitch_deg as f32,
        yaw_deg: s.yaw_deg as f32,
        vx_mps: s.vgx_dmps as f32 * 0.1,
        vy_mps: s.vgy_dmps as f32 * 0.1,
        vz_mps: s.vgz_dmps as f32 * 0.1,
        ax_mps2: s.agx_mg * 1e-3 * G_MPS2,
        ay_mps2: s.agy_mg * 1e-3 * G_MPS2,
        az_mps2: s.agz_mg * 1e-3 * G_MPS2,
        height_m: s.height_cm as f32 * 0.01,
        tof_m: s.tof_cm as f32 * 0.01,
        baro_m: s.baro_m,
        temp_c: s.temp_low_c.max(s.temp_high_c) as f32,
        flight_time_s: s.time_s as f32,
        battery_pct: s.battery_pct as f32,
        link_state: link.to_wire(),
        flight_state: flight.to_wire(),
        ..Default::default()
    }
}
