//! Latent meta-training and online inference on a two-task system in which the latent flips
//! the sign of the action's effect: y = s · a + 0.3 x + noise, s = −1 (task 0) or +1 (task 1).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::context_encoder::ContextEncoder;
use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::grid_posterior::GridPosterior;
use mbrl::model::latent::{LatentMode, LatentTraining};
use mbrl::model::online_posterior::{InferenceConfig, InferenceMethod, OnlinePosterior};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::trainer::{train, TrainConfig};
use mbrl::model::transitions::Transitions;
use mbrl::model::variational_posterior::VariationalPosterior;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const SIGNS: [f32; 2] = [-1.0, 1.0];

fn data(rows_per_task: usize, tasks: &[usize], seed: u64) -> Transitions {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let mut t = Transitions {
        inputs: Vec::new(),
        targets: Vec::new(),
        input_dim: 2,
        target_dim: 1,
        tasks: Vec::new(),
        episodes: Vec::new(),
    };
    for &task in tasks {
        for _ in 0..rows_per_task {
            let (x, a): (f32, f32) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            t.inputs.extend([x, a]);
            t.targets
                .push(SIGNS[task] * a + 0.3 * x + noise.sample(&mut rng));
            t.tasks.push(task as u32);
        }
    }
    t
}

fn meta_train(mode: LatentMode) -> ProbabilisticEnsemble {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut model =
        ProbabilisticEnsemble::new(3, 3, vec![32, 32], 1, Activation::Silu, || rng.random())
            .with_latent(1);
    let cfg = TrainConfig {
        batch_size: 64,
        max_epochs: 40,
        patience: 40,
        elites: 3,
        latent: Some(LatentTraining {
            dims: 1,
            mode,
            beta: 0.1,
        }),
        ..Default::default()
    };
    let report = train(&mut model, &data(1500, &[0, 1], 1), &cfg, |_| {}).unwrap();
    // With the right latent the system is nearly deterministic.
    assert!(report.holdout_mse_per_dim[0] < 0.01, "{report:?}");
    model
}

/// Online inference on fresh data of `task`; returns the posterior mean after each step.
fn infer(model: &ProbabilisticEnsemble, task: usize, steps: usize) -> Vec<f32> {
    let window = data(40, &[task], 50 + task as u64);
    let cfg = InferenceConfig {
        lr: 0.05,
        ..Default::default()
    };
    let mut q = VariationalPosterior::new(model, 1, &cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    (0..steps)
        .map(|_| {
            q.step(model, &window, 0, &mut rng);
            q.q.mean[0]
        })
        .collect()
}

#[test]
fn structured_meta_training_then_online_inference_finds_each_task() {
    let model = meta_train(LatentMode::Structured {
        labels: vec![vec![-1.0], vec![1.0]],
    });
    // μ stayed at the labels; σ shrank from the prior.
    assert_eq!(model.latents[0].mean, vec![-1.0]);
    assert_eq!(model.latents[1].mean, vec![1.0]);
    assert!(model.latents[0].sigma(0) < 0.5);
    for task in [0, 1] {
        let means = infer(&model, task, 150);
        let last = *means.last().unwrap();
        assert!(
            (last - SIGNS[task]).abs() < 0.35,
            "task {task}: posterior mean {last} after 150 steps"
        );
        // Converged early: within 0.5 of the label after 60 steps.
        assert!(
            (means[59] - SIGNS[task]).abs() < 0.5,
            "task {task} at 60: {}",
            means[59]
        );
    }
}

#[test]
fn unstructured_meta_training_separates_the_tasks_and_inference_picks_the_right_one() {
    let model = meta_train(LatentMode::Unstructured { tasks: 2 });
    let (z0, z1) = (model.latents[0].mean[0], model.latents[1].mean[0]);
    assert!(
        (z0 - z1).abs() > 0.8,
        "learned latents {z0} and {z1} are not distinguishable"
    );
    for (task, own, other) in [(0, z0, z1), (1, z1, z0)] {
        let last = *infer(&model, task, 150).last().unwrap();
        assert!(
            (last - own).abs() < (last - other).abs(),
            "task {task}: inferred {last}, own latent {own}, other {other}"
        );
    }
}

fn structured() -> ProbabilisticEnsemble {
    meta_train(LatentMode::Structured {
        labels: vec![vec![-1.0], vec![1.0]],
    })
}

#[test]
fn inference_stops_at_its_step_count_or_its_time_budget_and_resets_to_the_prior() {
    let model = structured();
    let window = data(40, &[1], 9);
    let mut q = OnlinePosterior::new(&model, 1, &InferenceConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let long = std::time::Duration::from_secs(60);
    assert_eq!(q.fit(&model, &window, 0, &mut rng, 25, long), 25);
    // A zero budget runs nothing; an exhausted budget stops before the count.
    let zero = std::time::Duration::ZERO;
    assert_eq!(q.fit(&model, &window, 0, &mut rng, 25, zero), 0);
    let short = std::time::Duration::from_millis(30);
    let n = q.fit(&model, &window, 0, &mut rng, u64::MAX, short);
    assert!(n > 0 && n < u64::MAX);
    assert!(q.posterior().mean[0] != 0.0);
    q.reset();
    assert_eq!(q.posterior(), &mbrl::model::gaussian::Gaussian::prior(1));
}

/// The variational posterior after `steps` steps, mean and σ.
fn variational(model: &ProbabilisticEnsemble, window: &Transitions, steps: usize) -> (f32, f32) {
    let mut q = VariationalPosterior::new(model, 1, &InferenceConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // The last quarter of the steps averaged: Adam's steady jitter around the optimum.
    let (mut mean, mut sigma) = (0.0, 0.0);
    let tail = steps / 4;
    for i in 0..steps {
        q.step(model, window, 0, &mut rng);
        if i >= steps - tail {
            mean += q.q.mean[0] / tail as f32;
            sigma += q.q.sigma(0) / tail as f32;
        }
    }
    (mean, sigma)
}

#[test]
fn the_grid_and_the_variational_posterior_agree_and_sharpen_with_the_window() {
    let model = structured();
    let mut sigmas = Vec::new();
    for rows in [10, 40] {
        let window = data(rows, &[1], 21);
        // Spacing 0.005: the grid's resolution well below the posterior's σ.
        let mut grid = GridPosterior::new(&model, 1, 1201, 3.0, 0.1, f32::INFINITY);
        assert_eq!(grid.update(&model, &window, 0), rows as u64);
        let (gm, gs) = (grid.q.mean[0], grid.q.sigma(0));
        let (vm, vs) = variational(&model, &window, 800);
        assert!(
            (gm - vm).abs() < 0.1,
            "{rows} rows: grid mean {gm}, variational {vm}"
        );
        assert!(
            (vs / gs - 1.0).abs() < 0.3,
            "{rows} rows: grid σ {gs}, variational {vs}"
        );
        assert!((gm - 1.0).abs() < 0.35, "{rows} rows: grid mean {gm}");
        sigmas.push(gs);
    }
    // One KL against all the window's evidence: 4× the rows, about half the σ.
    let ratio = sigmas[1] / sigmas[0];
    assert!((0.35..0.75).contains(&ratio), "σ {sigmas:?}");
}

#[test]
fn the_grid_follows_a_sliding_window_as_if_evaluated_afresh() {
    let model = structured();
    let all = data(60, &[0], 31);
    let slice = |from: usize, to: usize| Transitions {
        inputs: all.inputs[from * 2..to * 2].to_vec(),
        targets: all.targets[from..to].to_vec(),
        input_dim: 2,
        target_dim: 1,
        tasks: Vec::new(),
        episodes: Vec::new(),
    };
    let mut rolling = GridPosterior::new(&model, 1, 61, 3.0, 0.1, f32::INFINITY);
    for end in 1..=60usize {
        let start = end.saturating_sub(25);
        let n = rolling.update(&model, &slice(start, end), start as u64);
        assert_eq!(n, 1, "one new row per tick");
    }
    let mut fresh = GridPosterior::new(&model, 1, 61, 3.0, 0.1, f32::INFINITY);
    assert_eq!(fresh.update(&model, &slice(35, 60), 35), 25);
    assert_eq!(rolling.q, fresh.q);
    assert!(rolling.q.mean[0] < -0.5, "{:?}", rolling.q);
    // A window that does not continue the cache (a task change without reset) is redone.
    assert_eq!(rolling.update(&model, &slice(0, 10), 100), 10);
}

#[test]
fn a_context_encoder_trained_with_the_model_tells_the_tasks_apart_from_a_few_transitions() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut model =
        ProbabilisticEnsemble::new(3, 3, vec![32, 32], 1, Activation::Silu, || rng.random())
            .with_latent(1);
    model.encoder = Some(ContextEncoder::new(
        2,
        1,
        1,
        vec![32],
        Activation::Silu,
        || rng.random(),
    ));
    let cfg = TrainConfig {
        batch_size: 64,
        max_epochs: 40,
        patience: 40,
        elites: 3,
        latent: Some(LatentTraining {
            dims: 1,
            mode: LatentMode::Unstructured { tasks: 2 },
            beta: 0.1,
        }),
        context_rows: 16,
        ..Default::default()
    };
    let report = train(&mut model, &data(1500, &[0, 1], 1), &cfg, |_| {}).unwrap();
    assert!(report.holdout_mse_per_dim[0] < 0.02, "{report:?}");
    let (z0, z1) = (model.latents[0].mean[0], model.latents[1].mean[0]);
    assert!((z0 - z1).abs() > 0.8, "encoded tasks at {z0} and {z1}");
    // Online, the encoder's posterior of 8 fresh transitions of a task lies nearer its own
    // task's than the other's, and the window's rows are encoded once each.
    let cfg = InferenceConfig {
        method: InferenceMethod::Encoder,
        ..Default::default()
    };
    for (task, own, other) in [(0, z0, z1), (1, z1, z0)] {
        let window = data(8, &[task], 60 + task as u64);
        let mut q = OnlinePosterior::new(&model, 1, &cfg).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = q.fit(&model, &window, 0, &mut rng, 25, std::time::Duration::MAX);
        assert_eq!(n, 8);
        assert_eq!(
            q.fit(&model, &window, 0, &mut rng, 25, std::time::Duration::MAX),
            0
        );
        let m = q.posterior().mean[0];
        assert!(
            (m - own).abs() < (m - other).abs(),
            "task {task}: encoded {m}, own {own}, other {other}"
        );
    }
    // A model without an encoder cannot be asked for one.
    let plain = meta_train(LatentMode::Unstructured { tasks: 2 });
    assert_eq!(
        OnlinePosterior::new(&plain, 1, &cfg).err(),
        Some(mbrl::model::online_posterior::InferenceError::NoEncoder)
    );
}
