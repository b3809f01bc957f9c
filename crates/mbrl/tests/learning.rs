//! The trainer learns: NLL falls, a noisy linear system is recovered with its noise level,
//! and a seed reproduces the weights bit for bit.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::ensemble_mlp::{Activation, Workspace};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::trainer::{train, TrainConfig, TrainError};
use mbrl::model::transitions::Transitions;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const A: [[f32; 3]; 2] = [[0.8, -0.5, 0.3], [-0.2, 0.6, 1.1]];
const B: [f32; 2] = [0.1, -0.3];
const NOISE: f32 = 0.05;

fn linear_data(rows: usize, seed: u64) -> Transitions {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, NOISE).unwrap();
    let mut inputs = Vec::new();
    let mut targets = Vec::new();
    for _ in 0..rows {
        let x: [f32; 3] = [
            rng.random_range(-2.0..2.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.0..3.0),
        ];
        inputs.extend_from_slice(&x);
        for j in 0..2 {
            let y: f32 = (0..3).map(|k| A[j][k] * x[k]).sum::<f32>() + B[j];
            targets.push(y + noise.sample(&mut rng));
        }
    }
    Transitions {
        inputs,
        targets,
        input_dim: 3,
        target_dim: 2,
        tasks: Vec::new(),
        episodes: Vec::new(),
    }
}

fn model(seed: u64) -> ProbabilisticEnsemble {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    ProbabilisticEnsemble::new(3, 3, vec![32, 32], 2, Activation::Silu, || rng.random())
}

fn config() -> TrainConfig {
    TrainConfig {
        batch_size: 64,
        max_epochs: 60,
        patience: 60,
        elites: 2,
        ..Default::default()
    }
}

#[test]
fn a_noisy_linear_system_is_recovered_with_its_noise_level() {
    let data = linear_data(3000, 1);
    let mut m = model(2);
    let mut nll = Vec::new();
    let report = train(&mut m, &data, &config(), |e| nll.push(e.holdout_nll)).unwrap();
    assert!(
        nll.last().unwrap() < &(nll[0] - 3.0),
        "hold-out NLL {:?}",
        nll
    );
    assert_eq!(report.elites.len(), 2);
    assert_eq!(report.split, (2700, 300));
    for mse in &report.holdout_mse_per_dim {
        // The noise floor is 0.0025; the mean must come close to it.
        assert!(*mse < 0.0025 * 1.6, "hold-out MSE {mse}");
    }

    // Fresh inputs: the elite means are A x + b, the variance is the noise's.
    let test = linear_data(200, 99);
    let rows = test.rows();
    let mut ws = Workspace::new(m.net.shape(), rows);
    let members = m.members();
    let mut input = vec![0.0; members * rows * 3];
    for member in 0..members {
        m.normalise(
            &test.inputs,
            &mut input[member * rows * 3..(member + 1) * rows * 3],
        );
    }
    m.net.forward(&input, &mut ws);
    let mut mean = vec![0.0; members * rows * 2];
    let mut logvar = vec![0.0; members * rows * 2];
    m.split_output(&ws, &mut mean, &mut logvar);
    let e = report.elites[0];
    let mut se = 0.0;
    let mut lv = 0.0;
    for r in 0..rows {
        let x = &test.inputs[r * 3..r * 3 + 3];
        for j in 0..2 {
            let truth: f32 = (0..3).map(|k| A[j][k] * x[k]).sum::<f32>() + B[j];
            se += (mean[(e * rows + r) * 2 + j] - truth).powi(2);
            lv += logvar[(e * rows + r) * 2 + j];
        }
    }
    let rmse = (se / (2 * rows) as f32).sqrt();
    assert!(
        rmse < 0.03,
        "mean error {rmse} against the noiseless system"
    );
    let mean_lv = lv / (2 * rows) as f32;
    let expected = (NOISE * NOISE).ln();
    assert!(
        (mean_lv - expected).abs() < 0.7,
        "log-variance {mean_lv} vs {expected}"
    );
}

#[test]
fn training_is_bit_for_bit_reproducible_for_a_seed() {
    let data = linear_data(800, 3);
    let cfg = TrainConfig {
        max_epochs: 5,
        ..config()
    };
    let (mut a, mut b) = (model(4), model(4));
    let ra = train(&mut a, &data, &cfg, |_| {}).unwrap();
    let rb = train(&mut b, &data, &cfg, |_| {}).unwrap();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    let mut c = model(4);
    train(&mut c, &data, &TrainConfig { seed: 2, ..cfg }, |_| {}).unwrap();
    assert_ne!(a.net, c.net, "another seed, another bootstrap");
}

#[test]
fn bad_data_is_refused_with_a_reason() {
    let mut m = model(1);
    let data = linear_data(50, 1);
    assert!(matches!(
        train(&mut m, &data, &config(), |_| {}),
        Err(TrainError::TooFewRows { .. })
    ));
    let mut wide = linear_data(500, 1);
    wide.input_dim = 4;
    wide.inputs.truncate(wide.inputs.len() / 4 * 4);
    assert!(matches!(
        train(&mut m, &wide, &config(), |_| {}),
        Err(TrainError::Shape { what: "input", .. })
    ));
    let mut nan = linear_data(500, 1);
    nan.targets[7] = f32::NAN;
    assert_eq!(
        train(&mut m, &nan, &config(), |_| {}),
        Err(TrainError::NonFinite {
            what: "target",
            row: 3,
            column: 1
        })
    );
}
