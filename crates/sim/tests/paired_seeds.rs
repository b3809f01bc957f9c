//! Paired seeds: two flights of one seed that fly different commands meet the same
//! disturbances (wind, the onboard drift), so two controllers compared on a seed face the
//! same world; another seed is another world.
#![allow(clippy::unwrap_used)]

use nalgebra::Vector3;
use sim::{SimWorld, SimWorldParams};

/// The wind and drift of every tick of a 50 s realistic flight of `seed` under
/// `command(t)`, and where the drone ended.
fn disturbances(seed: u64, command: impl Fn(f64) -> Vector3<f64>) -> (Vec<[f32; 6]>, [f32; 3]) {
    let mut w = SimWorld::new(SimWorldParams::realistic(), seed).unwrap();
    let mut seen = Vec::new();
    for k in 0..200u64 {
        let g = w.ground_truth(k);
        let (a, b) = (g.wind_mps, g.velocity_bias_mps);
        seen.push([a[0], a[1], a[2], b[0], b[1], b[2]]);
        w.advance_tick(command(k as f64 * 0.25), 0.25, |_| {});
    }
    (seen, w.ground_truth(200).drone_pos_m)
}

#[test]
fn one_seed_gives_every_controller_the_same_disturbances() {
    let weave = |t: f64| Vector3::new((t * 0.7).sin() * 0.6, 0.0, (t * 1.3).cos() * 0.4);
    let hover = |_: f64| Vector3::zeros();
    let (a, end_a) = disturbances(7, weave);
    let (b, end_b) = disturbances(7, hover);
    assert!(
        (end_a[0] - end_b[0]).abs() > 0.05 || (end_a[2] - end_b[2]).abs() > 0.05,
        "the two flights flew apart: {end_a:?} against {end_b:?}"
    );
    assert!(
        a.iter().any(|d| d[0] != 0.0) && a.iter().any(|d| d[3] != 0.0),
        "the realistic rig has wind and drift"
    );
    assert_eq!(a, b, "the same seed, the same wind and drift");
    let (c, _) = disturbances(8, weave);
    assert_ne!(a, c, "another seed, another world");
}
