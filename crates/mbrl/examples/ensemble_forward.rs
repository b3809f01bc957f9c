//! Forward pass of the reference ensemble: 5 members, 67 → 3 × 200 → 6 (mean and
//! log-variance of a 3-D delta), SiLU, `rows` rows per member.
//!
//! `cargo run --release -p mbrl --example ensemble_forward -- --rows 10000`
//!
//! Prints a table (1 and 2 threads, 2,000 and 10,000 rows, and `--rows`) and, last,
//! `BENCH ensemble_forward rows=… ms=… gflops=…` for `--rows` on 2 threads.

use std::time::Instant;

use mbrl::model::ensemble_mlp::{Activation, EnsembleMlp, EnsembleShape, ParallelScratch};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// (p50 ms, p99 ms, GFLOP/s at p50).
fn measure(net: &EnsembleMlp, rows: usize, threads: usize) -> (f64, f64, f64) {
    let shape = net.shape();
    let input: Vec<f32> = (0..shape.members * rows * shape.input_dim)
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect();
    let mut out = vec![0.0; shape.members * rows * shape.output_dim];
    let mut scratch = ParallelScratch::new(shape, threads);
    let flops = (shape.members * rows * shape.flops_per_row()) as f64;
    // About a second of repetitions, at least 5.
    let reps = ((3e10 / flops) as usize).clamp(5, 2000);
    net.forward_parallel(&input, rows, &mut out, &mut scratch);
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        net.forward_parallel(&input, rows, &mut out, &mut scratch);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(&out);
    }
    ms.sort_by(f64::total_cmp);
    let p50 = percentile(&ms, 0.5);
    (p50, percentile(&ms, 0.99), flops / (p50 * 1e-3) / 1e9)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rows = 10_000usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--rows" => rows = args.next().ok_or("--rows needs a count")?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let shape = EnsembleShape {
        members: 5,
        input_dim: 67,
        hidden: vec![200, 200, 200],
        output_dim: 6,
        activation: Activation::Silu,
    };
    let mut seed = 12345u32;
    let net = EnsembleMlp::init(shape, || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32
    });
    println!("ensemble_forward: 5 members, 67 -> 200 -> 200 -> 200 -> 6, SiLU, f32");
    println!(
        "{:>8} {:>8} {:>10} {:>10} {:>10}",
        "rows", "threads", "p50 ms", "p99 ms", "GFLOP/s"
    );
    let mut sizes = vec![2_000, 10_000];
    if !sizes.contains(&rows) {
        sizes.push(rows);
    }
    let mut last = (0.0, 0.0, 0.0);
    for &r in &sizes {
        for threads in [1, 2] {
            let (p50, p99, gflops) = measure(&net, r, threads);
            println!("{r:>8} {threads:>8} {p50:>10.3} {p99:>10.3} {gflops:>10.1}");
            if r == rows && threads == 2 {
                last = (p50, p99, gflops);
            }
        }
    }
    println!(
        "BENCH ensemble_forward rows={rows} ms={:.3} gflops={:.1}",
        last.0, last.2
    );
    Ok(())
}
