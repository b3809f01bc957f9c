//! Latent meta-training and online inference on a two-task system in which the latent flips
//! the sign of the action's effect: y = s · a + 0.3 x + noise, s = −1 (task 0) or +1 (task 1).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::latent::{InferenceConfig, LatentMode, LatentPosterior, LatentTraining};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::trainer::{train, TrainConfig, Transitions};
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
    let mut q = LatentPosterior::new(
        model,
        1,
        InferenceConfig {
            lr: 0.05,
            ..Default::default()
        },
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    (0..steps)
        .map(|_| {
            q.step(model, &window, &mut rng);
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

#[test]
fn inference_stops_at_its_step_count_or_its_time_budget() {
    let model = meta_train(LatentMode::Structured {
        labels: vec![vec![-1.0], vec![1.0]],
    });
    let window = data(40, &[1], 9);
    let mut q = LatentPosterior::new(&model, 1, InferenceConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert_eq!(
        q.run(
            &model,
            &window,
            &mut rng,
            25,
            std::time::Duration::from_secs(60)
        ),
        25
    );
    assert_eq!(q.steps(), 25);
    // A zero budget runs nothing; an exhausted budget stops before the count.
    assert_eq!(
        q.run(&model, &window, &mut rng, 25, std::time::Duration::ZERO),
        0
    );
    let n = q.run(
        &model,
        &window,
        &mut rng,
        u64::MAX,
        std::time::Duration::from_millis(30),
    );
    assert!(n > 0 && n < u64::MAX);
}

#[test]
fn reset_returns_to_the_prior() {
    let model = meta_train(LatentMode::Structured {
        labels: vec![vec![-1.0], vec![1.0]],
    });
    let window = data(40, &[1], 9);
    let mut q = LatentPosterior::new(&model, 1, InferenceConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        q.step(&model, &window, &mut rng);
    }
    assert!(q.q.mean[0] != 0.0 && q.steps() == 20);
    q.reset();
    assert_eq!((q.q.mean[0], q.q.log_sigma[0], q.steps()), (0.0, 0.0, 0));
}
