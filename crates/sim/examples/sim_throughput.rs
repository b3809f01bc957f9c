//! Simulator speed on one core.
//!
//! `cargo run --release -p sim --example sim_throughput`
//!
//! Physics substeps (RK4 of the 18-D drone + payload state, with the string projection) per
//! second, and whole lockstep ticks (0.25 s of flight: 125 substeps at 2 ms, 7–8 camera
//! frames with tracker noise, the tick's three messages) per second, in process. Prints a
//! table and, last, `BENCH sim_throughput substeps_per_s=… lockstep_ticks_per_s=…`.

use std::time::Instant;

use nalgebra::Vector3;
use sim::{PayloadDrone, PayloadDroneParams, SimWorld, SimWorldParams};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Substeps: a swinging payload under a changing command.
    let mut drone =
        PayloadDrone::hovering(PayloadDroneParams::default(), Vector3::new(0.0, 0.0, 1.2))?;
    let n = 2_000_000u64;
    let start = Instant::now();
    for i in 0..n {
        let c = if (i / 500) % 2 == 0 { 0.8 } else { -0.8 };
        drone.step(Vector3::new(c, 0.0, 0.0), 0.002);
    }
    let substep_s = start.elapsed().as_secs_f64();
    let substeps_per_s = n as f64 / substep_s;
    std::hint::black_box(drone.state());

    // Lockstep ticks: what sim_world does per tick, minus the IPC.
    let mut world = SimWorld::new(
        SimWorldParams {
            wind_sigma_mps: 0.2,
            ..Default::default()
        },
        1,
    )?;
    let ticks = 20_000u64;
    let mut tick_us = Vec::with_capacity(ticks as usize);
    let start = Instant::now();
    for k in 0..ticks {
        let t = Instant::now();
        let out = world.tick_output(k);
        std::hint::black_box(out);
        let c = ((k * 37) % 11) as f64 / 10.0 - 0.5;
        world.advance(Vector3::new(c, 0.0, -c / 2.0), 0.25, |f| {
            std::hint::black_box(f);
        });
        tick_us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let ticks_per_s = ticks as f64 / start.elapsed().as_secs_f64();
    tick_us.sort_by(f64::total_cmp);

    println!("sim_throughput: one thread, RK4 at 2 ms, 30 Hz camera with tracker noise");
    println!("{:<28} {:>14}", "stat", "value");
    println!("{:<28} {:>14.0}", "physics substeps/s", substeps_per_s);
    println!("{:<28} {:>14.2}", "substep us", 1e6 / substeps_per_s);
    println!("{:<28} {:>14.0}", "lockstep ticks/s", ticks_per_s);
    println!("{:<28} {:>14.1}", "tick p50 us", percentile(&tick_us, 0.5));
    println!("{:<28} {:>14.1}", "tick p99 us", percentile(&tick_us, 0.99));
    println!(
        "{:<28} {:>14.0}",
        "x real time (4 ticks/s)",
        ticks_per_s / 4.0
    );
    println!("BENCH sim_throughput substeps_per_s={substeps_per_s:.0} lockstep_ticks_per_s={ticks_per_s:.0}");
    Ok(())
}
