//! The payload-on-string physics: energy, swing frequency, the string's effect, hover.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use sim::{DroneMode, PayloadDrone, PayloadDroneParams, G_MPS2};

const DT: f64 = 0.002;

fn undamped(length_m: f64) -> PayloadDroneParams {
    PayloadDroneParams {
        string_length_m: length_m,
        payload_drag_per_s: 0.0,
        swing_damping_per_s: 0.0,
        ..Default::default()
    }
}

/// A fixed pivot with the payload swung out by `angle_deg` in the x–z plane (and optionally
/// given a sideways velocity, for a conical swing).
fn swung(params: PayloadDroneParams, angle_deg: f64, sideways_mps: f64) -> PayloadDrone {
    let pivot = Vector3::new(0.0, 0.0, 1.5);
    let mut d = PayloadDrone::hovering(params.clone(), pivot).unwrap();
    d.set_mode(DroneMode::Fixed);
    let a = angle_deg.to_radians();
    let mut s = *d.state();
    s.payload_pos_m = pivot + Vector3::new(a.sin(), 0.0, -a.cos()) * params.string_length_m;
    s.payload_vel_mps = Vector3::new(0.0, sideways_mps, 0.0);
    d.set_state(s);
    d
}

#[test]
fn an_undamped_pendulum_on_a_fixed_drone_conserves_energy_within_half_a_percent() {
    for (angle, sideways) in [(30.0, 0.0), (20.0, 0.5)] {
        let mut d = swung(undamped(0.30), angle, sideways);
        let e0 = d.energy_j();
        // Energy relative to the lowest point, so the percentage is of the swing's energy.
        let bottom = 0.02 * G_MPS2 * (1.5 - 0.30);
        let mut worst: f64 = 0.0;
        for _ in 0..(10.0 / DT) as usize {
            d.step(Vector3::zeros(), DT);
            worst = worst.max(((d.energy_j() - e0) / (e0 - bottom)).abs());
            let len = (d.state().payload_pos_m - d.state().drone_pos_m).norm();
            assert!((len - 0.30).abs() < 1e-9, "string length drifted to {len}");
        }
        assert!(
            worst < 0.005,
            "energy drift {:.4} % over 10 s",
            worst * 100.0
        );
    }
}

/// Swing frequency from the zero crossings of the payload's x over `seconds`.
fn swing_frequency_rad_s(
    mut d: PayloadDrone,
    seconds: f64,
    pivot_x: impl Fn(&PayloadDrone) -> f64,
) -> f64 {
    let mut crossings = Vec::new();
    let mut prev = d.state().payload_pos_m.x - pivot_x(&d);
    let mut t = 0.0;
    for _ in 0..(seconds / DT) as usize {
        d.step(Vector3::zeros(), DT);
        t += DT;
        let x = d.state().payload_pos_m.x - pivot_x(&d);
        if prev < 0.0 && x >= 0.0 {
            crossings.push(t - DT * x / (x - prev)); // interpolated upward crossing
        }
        prev = x;
    }
    let periods = crossings.len() - 1;
    let period = (crossings[periods] - crossings[0]) / periods as f64;
    2.0 * std::f64::consts::PI / period
}

#[test]
fn the_swing_frequency_on_a_fixed_drone_matches_sqrt_g_over_l_within_5_percent() {
    for length in [0.18, 0.30] {
        let w = swing_frequency_rad_s(swung(undamped(length), 3.0, 0.0), 10.0, |_| 0.0);
        let expected = (G_MPS2 / length).sqrt();
        assert!(
            ((w - expected) / expected).abs() < 0.05,
            "L = {length}: {w:.3} rad/s vs sqrt(g/L) = {expected:.3}"
        );
    }
    // Design numbers: 7.4 rad/s at 18 cm, 5.7 at 30 cm.
    assert!(((G_MPS2 / 0.18f64).sqrt() - 7.4).abs() < 0.05);
    assert!(((G_MPS2 / 0.30f64).sqrt() - 5.7).abs() < 0.05);
}

#[test]
fn a_flying_drone_swings_faster_than_a_fixed_pivot_because_the_payload_moves_it() {
    // A free drone recoils against the swing: the two-body pendulum is stiffer, by about
    // sqrt(1 + m_L / m_Q) while the velocity loop is slower than the swing.
    let params = undamped(0.30);
    let mut d = PayloadDrone::hovering(params.clone(), Vector3::new(0.0, 0.0, 1.5)).unwrap();
    let mut s = *d.state();
    let a = 3.0f64.to_radians();
    s.payload_pos_m = s.drone_pos_m + Vector3::new(a.sin(), 0.0, -a.cos()) * 0.30;
    d.set_state(s);
    let flying = swing_frequency_rad_s(d, 6.0, |d| d.state().drone_pos_m.x);
    let fixed = (G_MPS2 / 0.30).sqrt();
    assert!(
        flying > fixed * 1.02,
        "flying {flying:.3} vs fixed {fixed:.3}"
    );
}

/// Payload x over time for a command sequence: 1 s right, 1 s stop, 1 s left, 2 s stop.
fn response(length_m: f64) -> Vec<f64> {
    let params = PayloadDroneParams {
        string_length_m: length_m,
        ..Default::default()
    };
    let mut d = PayloadDrone::hovering(params, Vector3::new(0.0, 0.0, 1.2)).unwrap();
    let mut xs = Vec::new();
    for (vx, secs) in [(0.8, 1.0), (0.0, 1.0), (-0.8, 1.0), (0.0, 2.0)] {
        for _ in 0..(secs / DT) as usize {
            d.step(Vector3::new(vx, 0.0, 0.0), DT);
            xs.push(d.state().payload_pos_m.x);
        }
    }
    xs
}

#[test]
fn an_18_cm_and_a_30_cm_string_respond_measurably_differently_to_the_same_commands() {
    let (short, long) = (response(0.18), response(0.30));
    let rms = (short
        .iter()
        .zip(&long)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / short.len() as f64)
        .sqrt();
    // In the image (600 px focal length at 2.5 m) 1 cm is 2.4 px, 2.4 times the tracker's
    // centroid noise; the sim gives about 1.8 cm (4 px) RMS.
    assert!(rms > 0.01, "payload x differs by only {:.4} m RMS", rms);
}

#[test]
fn the_velocity_loop_hovers_with_the_payload_and_tracks_commands() {
    let mut d =
        PayloadDrone::hovering(PayloadDroneParams::default(), Vector3::new(0.0, 0.0, 1.2)).unwrap();
    for _ in 0..(5.0 / DT) as usize {
        d.step(Vector3::zeros(), DT);
    }
    let z = d.state().drone_pos_m.z;
    assert!((z - 1.2).abs() < 0.01, "hover drifted to z = {z}");
    for _ in 0..(3.0 / DT) as usize {
        d.step(Vector3::new(0.5, 0.0, -0.5), DT);
    }
    let v = d.state().drone_vel_mps;
    let scale = d.params().command_scale_mps;
    assert!((v.x - 0.5 * scale).abs() < 0.03, "vx {}", v.x);
    assert!((v.z + 0.5 * scale).abs() < 0.03, "vz {}", v.z);
    // Commands beyond the range are clamped.
    let mut e = d.clone();
    let mut f = d.clone();
    for _ in 0..(1.0 / DT) as usize {
        e.step(Vector3::new(5.0, 0.0, 0.0), DT);
        f.step(Vector3::new(1.0, 0.0, 0.0), DT);
    }
    assert_eq!(e.state(), f.state());
}

#[test]
fn out_of_range_parameters_are_rejected_by_name() {
    let bad = PayloadDroneParams {
        tau_v_s: 0.0,
        ..Default::default()
    };
    let err = PayloadDrone::hovering(bad, Vector3::zeros()).unwrap_err();
    assert_eq!(err.name, "tau_v_s");
    let bad = PayloadDroneParams {
        string_length_m: f64::NAN,
        ..Default::default()
    };
    assert_eq!(
        PayloadDrone::hovering(bad, Vector3::zeros())
            .unwrap_err()
            .name,
        "string_length_m"
    );
}
