//! Forward pass of the reference ensemble: 5 members, 67 → 3 × 200 → 6 (mean and
//! log-variance of a 3-D delta), SiLU, `rows` rows per member, through the planner's packed
//! inference path.
//!
//! `cargo run --release -p mbrl --example ensemble_forward -- --rows 10000 [--kernel K]
//! [--sizes 200,1000] [--threads 2]`
//!
//! `--kernel` (or `LF_KERNEL`): `auto` (the detected kernel), `f32` (the detected f32 kernel), a kernel's name, or `all`
//! (every kernel this CPU runs, side by side). Prints the kernel(s), a table (`--threads`,
//! default 1 and 2; `--sizes`, default 200, 1,000, 2,000 and 10,000 rows, and `--rows`) and,
//! last, `BENCH ensemble_forward kernel=… rows=… ms=… gflops=…` for `--rows` on the most
//! threads with the first kernel.

use std::time::Instant;

use mbrl::inference::kernel::{Kernel, KERNEL_ENV};
use mbrl::inference::packed_ensemble::PackedEnsemble;
use mbrl::inference::worker_pool::WorkerPool;
use mbrl::model::ensemble_mlp::{Activation, EnsembleMlp, EnsembleShape};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// (p50 ms, p99 ms, GFLOP/s at p50).
fn measure(
    net: &EnsembleMlp,
    packed: &PackedEnsemble,
    rows: usize,
    threads: usize,
) -> (f64, f64, f64) {
    let shape = net.shape();
    let input: Vec<f32> = (0..shape.members * rows * shape.input_dim)
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect();
    let mut out = vec![0.0; shape.members * rows * shape.output_dim];
    let Ok(mut pool) = WorkerPool::new(threads) else {
        panic!("cannot start {threads} threads");
    };
    let mut scratch: Vec<_> = (0..threads).map(|_| packed.block_scratch()).collect();
    let flops = (shape.members * rows * shape.flops_per_row()) as f64;
    // About a second of repetitions, at least 5.
    let reps = ((3e10 / flops) as usize).clamp(5, 2000);
    packed.forward(&input, rows, &mut out, &mut pool, &mut scratch);
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        packed.forward(&input, rows, &mut out, &mut pool, &mut scratch);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(&out);
    }
    ms.sort_by(f64::total_cmp);
    let p50 = percentile(&ms, 0.5);
    (p50, percentile(&ms, 0.99), flops / (p50 * 1e-3) / 1e9)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rows = 10_000usize;
    let mut kernel = std::env::var(KERNEL_ENV).unwrap_or_else(|_| "auto".to_owned());
    let mut sizes = vec![200, 1_000, 2_000, 10_000];
    let mut thread_counts = vec![1, 2];
    let list = |s: Option<String>, what: &str| -> Result<Vec<usize>, String> {
        let s = s.ok_or(format!("{what} needs a list such as 1,2"))?;
        s.split(',')
            .map(|v| v.trim().parse().map_err(|e| format!("{what} {v:?}: {e}")))
            .collect()
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--rows" => rows = args.next().ok_or("--rows needs a count")?.parse()?,
            "--kernel" => kernel = args.next().ok_or("--kernel needs a name")?,
            "--sizes" => sizes = list(args.next(), "--sizes")?,
            "--threads" => thread_counts = list(args.next(), "--threads")?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let kernels = Kernel::select_list(&kernel)?;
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
    println!("ensemble_forward: 5 members, 67 -> 200 -> 200 -> 200 -> 6, SiLU");
    println!("{}", Kernel::report(&kernels));
    println!(
        "{:>12} {:>8} {:>8} {:>10} {:>10} {:>10}",
        "kernel", "rows", "threads", "p50 ms", "p99 ms", "GFLOP/s"
    );
    if !sizes.contains(&rows) {
        sizes.push(rows);
    }
    let mut last = None;
    for &r in &sizes {
        for &k in &kernels {
            let packed = PackedEnsemble::new(&net, k);
            for &threads in &thread_counts {
                let (p50, p99, gflops) = measure(&net, &packed, r, threads);
                println!("{k:>12} {r:>8} {threads:>8} {p50:>10.3} {p99:>10.3} {gflops:>10.1}");
                let most = thread_counts.iter().max() == Some(&threads);
                if r == rows && most && last.is_none() {
                    last = Some((k, p50, gflops));
                }
            }
        }
    }
    if let Some((k, ms, gflops)) = last {
        println!("BENCH ensemble_forward kernel={k} rows={rows} ms={ms:.3} gflops={gflops:.1}");
    }
    Ok(())
}
