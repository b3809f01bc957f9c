//! The 12-D Crazyflie-like quadcopter: hover, set-point tracking, the payload's effect.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use sim::{Quadcopter, QuadcopterParams, G_MPS2};

const DT: f64 = 0.001;

fn quad(payload_kg: f64) -> Quadcopter {
    let params = QuadcopterParams {
        payload_mass_kg: payload_kg,
        ..Default::default()
    };
    Quadcopter::hovering(params, Vector3::new(0.0, 0.0, 1.0)).unwrap()
}

fn fly(q: &mut Quadcopter, action: [f64; 3], seconds: f64) {
    for _ in 0..(seconds / DT).round() as usize {
        q.step(action, DT);
    }
}

#[test]
fn the_scaled_vehicle_lifts_the_heaviest_payload_with_margin() {
    let p = QuadcopterParams {
        payload_mass_kg: 0.1,
        ..Default::default()
    };
    let ratio = 4.0 * p.motor_max_thrust_n / (p.mass_kg() * G_MPS2);
    assert!(ratio > 2.0, "thrust/weight {ratio}");
    // A real Crazyflie (0.15 N a motor) could not: the scaling is needed and rejected without.
    let real = QuadcopterParams {
        motor_max_thrust_n: 0.15,
        ..p
    };
    assert_eq!(real.validate().unwrap_err().name, "motor_max_thrust_n");
}

#[test]
fn it_holds_its_height_with_every_payload() {
    for m in [0.0, 0.05, 0.1] {
        let mut q = quad(m);
        fly(&mut q, [0.0, 0.0, 0.0], 3.0);
        let z = q.state().pos_m.z;
        assert!((z - 1.0).abs() < 0.02, "payload {m} kg: z = {z}");
        assert!(q.state().vel_mps.norm() < 0.01);
    }
}

#[test]
fn it_tracks_roll_pitch_and_yaw_rate_set_points() {
    let mut q = quad(0.0);
    fly(&mut q, [0.15, -0.1, 0.5], 1.5);
    let s = q.state();
    assert!(
        (s.euler_rad.x - 0.15).abs() < 0.01,
        "roll {}",
        s.euler_rad.x
    );
    assert!(
        (s.euler_rad.y + 0.1).abs() < 0.01,
        "pitch {}",
        s.euler_rad.y
    );
    assert!(
        (s.rates_rad_s.z - 0.5).abs() < 0.05,
        "yaw rate {}",
        s.rates_rad_s.z
    );
    // Height held while tilted, so the tilt accelerates the vehicle sideways.
    assert!((s.pos_m.z - 1.0).abs() < 0.05, "z {}", s.pos_m.z);
    assert!(s.vel_mps.xy().norm() > 0.5);
}

#[test]
fn the_payload_mass_changes_the_response_to_the_same_actions() {
    let trace = |m: f64| {
        let mut q = quad(m);
        let mut v = Vec::new();
        for k in 0..60 {
            let a = if (k / 10) % 2 == 0 { 0.2 } else { -0.2 };
            fly(&mut q, [a, 0.0, 0.0], 0.05);
            v.push(q.state().physical());
        }
        v
    };
    let (light, heavy) = (trace(0.0), trace(0.1));
    let rms = |i: usize| {
        (light
            .iter()
            .zip(&heavy)
            .map(|(a, b)| (a[i] - b[i]).powi(2))
            .sum::<f64>()
            / light.len() as f64)
            .sqrt()
    };
    // Roll tilts the thrust sideways (along y, index 4): the sideways velocity and the roll
    // rate (index 9) both differ clearly.
    let dv = rms(4);
    assert!(dv > 0.05, "velocity differs by {dv} m/s RMS");
    assert!(rms(9) > 0.05, "roll rate differs by {} rad/s RMS", rms(9));
}

#[test]
fn actions_beyond_the_limits_are_clamped() {
    let q = quad(0.0);
    assert_eq!(q.clamp_action([1.0, -1.0, f64::NAN]), [0.3, -0.3, 0.0]);
}
