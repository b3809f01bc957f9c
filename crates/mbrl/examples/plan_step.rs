//! One MPC plan step: CEM over the reference ensemble (5 members, 67 → 3×200 → 6, 1-D z)
//! with TS∞ particle rollouts, horizon 5.
//!
//! `cargo run --release -p mbrl --example plan_step -- --preset default [--kernel K]`
//!
//! Presets: `released` (pop 50, 1 particle, 3 iterations, 10 elites), `default` (pop 200,
//! 5 particles — one per member —, 4 iterations, 20 elites), `pets` (pop 500, 20 particles,
//! 5 iterations, 50 elites), or `all`. `--kernel` (or `LF_KERNEL`): `auto`, `f32`, a kernel's
//! name or `all` (each kernel this CPU runs). Prints the kernel, a table and, last,
//! `BENCH plan_step kernel=… preset=… p50_ms=… p99_ms=… gflops=…` for the chosen preset
//! (`default` for `all`) with the first kernel.

use std::time::Instant;

use mbrl::inference::kernel::{Kernel, KERNEL_ENV};
use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::gaussian::Gaussian;
use mbrl::model::history::{HistoryLayout, HistoryWindow};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::planning::cem::{CemConfig, CemOptimizer};
use mbrl::planning::cost::TrackingCost;
use mbrl::planning::model_objective::{ModelObjective, RolloutScratch};
use mbrl::planning::paths::{circle, DEFAULT_AREA};
use mbrl::planning::waypoints::WaypointFollower;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Preset {
    name: &'static str,
    population: usize,
    particles: usize,
    iterations: u32,
    elites: usize,
}

const PRESETS: [Preset; 3] = [
    Preset {
        name: "released",
        population: 50,
        particles: 1,
        iterations: 3,
        elites: 10,
    },
    Preset {
        name: "default",
        population: 200,
        particles: 5,
        iterations: 4,
        elites: 20,
    },
    Preset {
        name: "pets",
        population: 500,
        particles: 20,
        iterations: 5,
        elites: 50,
    },
];

const H: usize = 5;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// (p50 ms, p99 ms, GFLOP/s at p50).
fn run(model: &ProbabilisticEnsemble, p: &Preset, kernel: Kernel) -> (f64, f64, f64) {
    let layout = HistoryLayout::RELEASED;
    let mut history = HistoryWindow::new(layout, [0.5, 0.5, DEFAULT_AREA]);
    let mut follower = WaypointFollower::new(circle(50, DEFAULT_AREA), 1.0);
    follower.tick(Some([0.75, 0.35, DEFAULT_AREA]));
    let cost = TrackingCost::default();
    let mut cem = CemOptimizer::new(CemConfig {
        horizon: H,
        action_dim: 3,
        lower: vec![-1.0; 3],
        upper: vec![1.0; 3],
        population: p.population,
        elites: p.elites,
        iterations: p.iterations,
        alpha: 0.1,
        seed: 1,
    });
    let mut scratch = RolloutScratch::new(model, &history, p.population, p.particles, 2, kernel);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let q = Gaussian {
        mean: vec![0.8],
        log_sigma: vec![-1.5],
    };
    let mut goals = [[0.0f32; 3]; H + 1];
    let plans = if p.population * p.particles > 5000 {
        20
    } else {
        60
    };
    let mut ms = Vec::with_capacity(plans);
    for i in 0..plans + 3 {
        follower.goals(&mut goals);
        let t = Instant::now();
        let mut obj = ModelObjective {
            model,
            history: &history,
            latent: Some(&q),
            goals: &goals,
            cost: &cost,
            previous_action: [0.0; 3],
            scratch: &mut scratch,
            rng: &mut rng,
        };
        cem.optimize(&mut obj, None);
        let action = [cem.solution()[0], cem.solution()[1], cem.solution()[2]];
        cem.shift();
        if i >= 3 {
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        // Move the scene on as if the action had been flown.
        let c = history.current();
        history.push(
            action,
            [c[0] + 0.01 * action[0], c[1] - 0.01 * action[2], c[2]],
        );
        follower.tick(Some(history.current()));
    }
    ms.sort_by(f64::total_cmp);
    let flops_per_row = model.net.shape().flops_per_row() as f64;
    let flops =
        p.iterations as f64 * H as f64 * (p.population * p.particles) as f64 * flops_per_row;
    let p50 = percentile(&ms, 0.5);
    (p50, percentile(&ms, 0.99), flops / (p50 * 1e-3) / 1e9)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut preset = "default".to_owned();
    let mut kernel = std::env::var(KERNEL_ENV).unwrap_or_else(|_| "auto".to_owned());
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--preset" => preset = args.next().ok_or("--preset needs a name")?,
            "--kernel" => kernel = args.next().ok_or("--kernel needs a name")?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let chosen: Vec<&Preset> = match preset.as_str() {
        "all" => PRESETS.iter().collect(),
        name => vec![PRESETS.iter().find(|p| p.name == name).ok_or(format!(
            "unknown preset {name}: released, default, pets, all"
        ))?],
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let model = ProbabilisticEnsemble::new(5, 67, vec![200, 200, 200], 3, Activation::Silu, || {
        rng.random()
    })
    .with_latent(1);
    let kernels = Kernel::select_list(&kernel)?;
    println!("plan_step: CEM, TS-inf, H {H}, 5 x (67 -> 200 -> 200 -> 200 -> 6), 2 threads");
    println!("{}", Kernel::report(&kernels));
    println!(
        "{:>12} {:>10} {:>6} {:>9} {:>6} {:>10} {:>10} {:>9}",
        "kernel", "preset", "pop", "particles", "iters", "p50 ms", "p99 ms", "GFLOP/s"
    );
    let mut last = None;
    for p in &chosen {
        for &k in &kernels {
            let (p50, p99, gflops) = run(&model, p, k);
            println!(
                "{k:>12} {:>10} {:>6} {:>9} {:>6} {p50:>10.2} {p99:>10.2} {gflops:>9.1}",
                p.name, p.population, p.particles, p.iterations
            );
            let chosen = p.name == preset || (preset == "all" && p.name == "default");
            if chosen && last.is_none() {
                last = Some((k, p.name, p50, p99, gflops));
            }
        }
    }
    if let Some((k, name, p50, p99, gflops)) = last {
        println!(
            "BENCH plan_step kernel={k} preset={name} p50_ms={p50:.2} p99_ms={p99:.2} gflops={gflops:.1}"
        );
    }
    Ok(())
}
