//! The model objective's rollouts: TS∞ member assignment, history, determinism.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::history::{HistoryLayout, HistoryWindow};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::planning::cem::{CemConfig, CemOptimizer};
use mbrl::planning::cost::TrackingCost;
use mbrl::planning::model_objective::{ModelObjective, RolloutScratch};
use mbrl::planning::objective::Objective;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const B: usize = 4;
const H: usize = 5;

/// A "model" whose member m always predicts du = 0.01 · (m + 1), nothing else, no noise.
fn reporting_model(layout: HistoryLayout) -> ProbabilisticEnsemble {
    let mut m =
        ProbabilisticEnsemble::new(B, layout.feature_dim(), vec![], 3, Activation::Silu, || 0.5);
    let l = &mut m.net.layers[0];
    l.weights.fill(0.0);
    for member in 0..B {
        let b = &mut l.bias[member * 6..(member + 1) * 6];
        b.copy_from_slice(&[0.01 * (member + 1) as f32, 0.0, 0.0, -100.0, -100.0, -100.0]);
    }
    m.bounds.min = vec![-40.0; 3];
    m
}

#[test]
fn every_particle_keeps_one_member_for_the_whole_horizon() {
    let layout = HistoryLayout {
        obs_history: 2,
        action_history: 2,
    };
    let model = reporting_model(layout);
    let history = HistoryWindow::new(layout, [0.0, 0.5, 0.001]);
    let (pop, k) = (3, 6);
    let mut scratch = RolloutScratch::new(&model, &history, pop, k, 2);
    let goals = [[0.0, 0.5, 0.001]; H + 1];
    let cost = TrackingCost {
        obs_sigma: [1.0, 1.0, 1.0],
        ..Default::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut obj = ModelObjective {
        model: &model,
        history: &history,
        latent: None,
        goals: &goals,
        cost: &cost,
        previous_action: [0.0; 3],
        scratch: &mut scratch,
        rng: &mut rng,
    };
    let seqs = vec![0.3f32; pop * H * 3];
    let mut costs = vec![0.0; pop];
    obj.evaluate(&seqs, &mut costs);
    assert_eq!(
        scratch.forward_passes, H as u64,
        "one batched pass per horizon step"
    );
    for (i, &c) in scratch.particle_costs().iter().enumerate() {
        // Particle i runs member i % B at every step: u_t = t · δ_m, cost Σ_t u_t / 3.
        let delta = 0.01 * ((i % B) + 1) as f32;
        let expected: f32 = (1..=H).map(|t| t as f32 * delta).sum::<f32>() / 3.0;
        assert!(
            (c - expected).abs() < 1e-5,
            "particle {i}: {c} vs {expected}"
        );
    }
}

#[test]
fn the_predicted_path_is_the_mean_over_the_candidate_s_particles() {
    let layout = HistoryLayout {
        obs_history: 2,
        action_history: 2,
    };
    let model = reporting_model(layout);
    let history = HistoryWindow::new(layout, [0.1, 0.5, 0.001]);
    let mut scratch = RolloutScratch::new(&model, &history, 10, B, 2);
    let goals = [[0.0, 0.5, 0.001]; H + 1];
    let cost = TrackingCost::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut obj = ModelObjective {
        model: &model,
        history: &history,
        latent: None,
        goals: &goals,
        cost: &cost,
        previous_action: [0.0; 3],
        scratch: &mut scratch,
        rng: &mut rng,
    };
    let path = obj.predict_path(&[0.0; H * 3]).to_vec();
    assert_eq!(path.len(), H + 1);
    assert_eq!(
        path[0],
        [0.1, 0.5, 0.001],
        "starts at the current observation"
    );
    // B particles, one per member: the mean step is 0.01 · (1 + 2 + 3 + 4) / 4 = 0.025.
    for (t, p) in path.iter().enumerate() {
        assert!(
            (p[0] - (0.1 + 0.025 * t as f32)).abs() < 1e-5,
            "step {t}: {p:?}"
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_costs_and_plan() {
    let layout = HistoryLayout::RELEASED;
    let mut rng0 = ChaCha8Rng::seed_from_u64(3);
    let model = ProbabilisticEnsemble::new(
        5,
        layout.feature_dim() + 1,
        vec![32, 32],
        3,
        Activation::Silu,
        || {
            use rand::Rng;
            rng0.random()
        },
    )
    .with_latent(1);
    let history = HistoryWindow::new(layout, [0.4, 0.4, 0.0005]);
    let goals = [[0.5, 0.4, 0.0005]; H + 1];
    let cost = TrackingCost::default();
    let plan = |seed: u64| {
        let cfg = CemConfig {
            horizon: H,
            action_dim: 3,
            lower: vec![-1.0; 3],
            upper: vec![1.0; 3],
            population: 40,
            elites: 5,
            iterations: 3,
            alpha: 0.1,
            seed,
        };
        let mut cem = CemOptimizer::new(cfg);
        let mut scratch = RolloutScratch::new(&model, &history, 40, 4, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q = mbrl::model::latent::Gaussian::prior(1);
        let mut obj = ModelObjective {
            model: &model,
            history: &history,
            latent: Some(&q),
            goals: &goals,
            cost: &cost,
            previous_action: [0.0; 3],
            scratch: &mut scratch,
            rng: &mut rng,
        };
        let out = cem.optimize(&mut obj, None);
        (cem.solution().to_vec(), out.cost)
    };
    assert_eq!(plan(9), plan(9));
    assert_ne!(plan(9).0, plan(10).0);
}
