//! Every inference kernel this CPU runs against the training code's forward pass (the
//! reference), on shapes that exercise every tile height, the narrow last panel and the
//! masked stores; and the parallel pass against the single-threaded one, bit for bit.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::inference::kernel::Kernel;
use mbrl::inference::packed_ensemble::{PackedEnsemble, BLOCK_ROWS, PORTABLE_BLOCK_ROWS};
use mbrl::inference::worker_pool::WorkerPool;
use mbrl::model::ensemble_mlp::{Activation, EnsembleMlp, EnsembleShape, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn kernels() -> Vec<Kernel> {
    let k = Kernel::available();
    println!("kernels on this CPU: {k:?}");
    k
}

fn net(shape: &EnsembleShape, seed: u64) -> EnsembleMlp {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut net = EnsembleMlp::init(shape.clone(), || rng.random::<f32>());
    for l in &mut net.layers {
        for b in &mut l.bias {
            *b = rng.random_range(-0.5..0.5);
        }
    }
    net
}

/// Largest |a − b| / (1 + |b|) (infinite where only one of them is NaN).
fn worst(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| match (x.is_nan(), y.is_nan()) {
            (false, false) => (x - y).abs() / (1.0 + y.abs()),
            (true, true) => 0.0,
            _ => f32::INFINITY,
        })
        .fold(0.0, f32::max)
}

fn check(shape: &EnsembleShape, rows_list: &[usize]) {
    check_range(shape, rows_list, 2.0);
}

/// As [`check`], inputs uniform in ±`range`.
fn check_range(shape: &EnsembleShape, rows_list: &[usize], range: f32) {
    let net = net(shape, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    // The bf16 kernel is checked at the planner's magnitudes only: with inputs in the
    // hundreds, its 8-bit mantissas lose what cancels in the dot products.
    for kernel in kernels().into_iter().filter(|k| k.is_f32() || range <= 2.0) {
        let packed = PackedEnsemble::new(&net, kernel);
        // f32 kernels differ from the reference by FMA and summation order only; the bf16
        // one rounds its middle layers' weights and inputs to 8 bits of mantissa.
        // With inputs in the hundreds, sums of thousands cancel: rounding shows more.
        let tolerance = match (kernel.is_f32(), range <= 2.0) {
            (true, true) => 2e-6,
            (true, false) => 1e-4,
            (false, _) => 1e-2,
        };
        for &rows in rows_list {
            let input: Vec<f32> = (0..shape.members * rows * shape.input_dim)
                .map(|_| rng.random_range(-range..range))
                .collect();
            let mut ws = Workspace::new(shape, rows);
            net.forward(&input, &mut ws);
            let n_out = shape.members * rows * shape.output_dim;
            let mut alone = vec![f32::NAN; n_out];
            let mut s = vec![packed.block_scratch()];
            let mut pool = WorkerPool::new(1).unwrap();
            packed.forward(&input, rows, &mut alone, &mut pool, &mut s);
            let err = worst(&alone, ws.output());
            println!("{kernel} {rows} rows: worst error {err:e}");
            assert!(
                err <= tolerance,
                "{kernel}, {rows} rows: error {err:e} > {tolerance:e}"
            );
            for threads in [2, 3] {
                let mut pool = WorkerPool::new(threads).unwrap();
                let mut s: Vec<_> = (0..threads).map(|_| packed.block_scratch()).collect();
                let mut out = vec![f32::NAN; n_out];
                packed.forward(&input, rows, &mut out, &mut pool, &mut s);
                assert_eq!(out, alone, "{kernel}, {rows} rows, {threads} threads");
            }
        }
    }
}

#[test]
fn every_kernel_matches_the_reference_forward_pass_on_the_planner_shape() {
    let shape = EnsembleShape {
        members: 5,
        input_dim: 67,
        hidden: vec![200, 200, 200],
        output_dim: 6,
        activation: Activation::Silu,
    };
    check(
        &shape,
        &[1, 10, 13, 200, BLOCK_ROWS + 7, PORTABLE_BLOCK_ROWS + 3],
    );
}

#[test]
fn every_kernel_matches_the_reference_on_odd_widths_and_relu() {
    // Widths that are not multiples of any vector (7, 17, 33, 5) and an odd hidden width
    // before a hidden layer (the bf16 kernel keeps that layer in f32).
    for (hidden, activation) in [
        (vec![17, 33], Activation::Relu),
        (vec![33, 48, 16], Activation::Silu),
        (vec![8], Activation::Silu),
    ] {
        let shape = EnsembleShape {
            members: 3,
            input_dim: 7,
            hidden,
            output_dim: 5,
            activation,
        };
        check(&shape, &[1, 2, 11, 12, 25, 2 * BLOCK_ROWS + 1]);
    }
}

#[test]
fn pre_activations_far_outside_the_exponential_s_range_saturate_as_in_the_reference() {
    // Inputs of ±400 put pre-activations at hundreds: e^−x overflows and underflows (the
    // f32 kernels).
    let shape = EnsembleShape {
        members: 2,
        input_dim: 9,
        hidden: vec![32, 32],
        output_dim: 4,
        activation: Activation::Silu,
    };
    check_range(&shape, &[1, 30], 400.0);
}
