//! The model objective's rollouts: TS∞ member assignment, history, determinism.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::inference::kernel::Kernel;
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
    let mut scratch = RolloutScratch::new(&model, &history, pop, k, 2, Kernel::detect());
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
    let mut scratch = RolloutScratch::new(&model, &history, 10, B, 2, Kernel::detect());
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
        let mut scratch = RolloutScratch::new(&model, &history, 40, 4, 2, Kernel::detect());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q = mbrl::model::gaussian::Gaussian::prior(1);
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

/// The rollout as it was written before it was split into parts: particle order, one
/// member-major batch per step through the training code's forward pass, the noise drawn
/// step by step. Returns each candidate's cost and candidate 0's mean path.
#[allow(clippy::too_many_arguments)]
fn sequential_rollout(
    model: &ProbabilisticEnsemble,
    history: &HistoryWindow,
    q: &mbrl::model::gaussian::Gaussian,
    goals: &[[f32; 3]],
    cost: &TrackingCost,
    seqs: &[f32],
    pop: usize,
    k: usize,
    seed: u64,
) -> (Vec<f32>, Vec<[f32; 3]>) {
    use mbrl::model::ensemble_mlp::Workspace;
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (n, b, din, dz) = (
        pop * k,
        model.members(),
        model.input_dim(),
        model.latent_dims,
    );
    let r = n.div_ceil(b);
    let fd = history.layout().feature_dim();
    let mut start = vec![0.0; fd];
    history.features([0.0; 3], &mut start);
    // Per particle: its feature row (current, histories), newest first.
    let mut rows: Vec<Vec<f32>> = vec![start.clone(); n];
    let mut z = vec![0.0f32; n * dz];
    for i in 0..n {
        for j in 0..dz {
            let e: f32 = StandardNormal.sample(&mut rng);
            z[i * dz + j] = q.mean[j] + e * q.sigma(j);
        }
    }
    let (ho, ha) = (
        history.layout().obs_history,
        history.layout().action_history,
    );
    let mut costs = vec![0.0f32; n];
    let mut path = vec![[start[0], start[1], start[2]]];
    let mut ws = Workspace::new(model.net.shape(), r);
    let d = model.output_dim();
    for t in 0..H {
        let mut input = vec![0.0f32; b * r * din];
        for i in 0..n {
            let (member, row) = (i % b, i / b);
            let x = &mut input[(member * r + row) * din..(member * r + row + 1) * din];
            let a = &seqs[((i / k) * H + t) * 3..((i / k) * H + t + 1) * 3];
            x[..fd - 3].copy_from_slice(&rows[i][..fd - 3]);
            x[fd - 3..fd].copy_from_slice(a);
            x[fd..].copy_from_slice(&z[i * dz..(i + 1) * dz]);
            for (v, (mean, std)) in x
                .iter_mut()
                .zip(model.input_norm.mean.iter().zip(&model.input_norm.std))
            {
                *v = (*v - mean) / std;
            }
        }
        model.net.forward(&input, &mut ws);
        let mut mean = [0.0f32; 3];
        for i in 0..n {
            let (member, row) = (i % b, i / b);
            let out = &ws.output()[(member * r + row) * 2 * d..(member * r + row + 1) * 2 * d];
            let a = &seqs[((i / k) * H + t) * 3..((i / k) * H + t + 1) * 3];
            let cur = [rows[i][0], rows[i][1], rows[i][2]];
            let mut next = [0.0f32; 3];
            for j in 0..3 {
                let lv = model.bounds.bound(j, out[d + j]).0;
                let e: f32 = StandardNormal.sample(&mut rng);
                next[j] = cur[j]
                    + (out[j] + e * (0.5 * lv).exp()) * model.target_norm.std[j]
                    + model.target_norm.mean[j];
            }
            let f = &mut rows[i];
            f.copy_within(3..3 + 3 * (ho - 1), 6);
            f[3..6].copy_from_slice(&cur);
            let o = 3 + 3 * ho;
            f.copy_within(o..o + 3 * (ha - 1), o + 3);
            f[o..o + 3].copy_from_slice(a);
            f[..3].copy_from_slice(&next);
            costs[i] += cost.step(&next, &goals[t + 1]);
            if i < k {
                for (m, c) in mean.iter_mut().zip(&next) {
                    *m += c / k as f32;
                }
            }
        }
        path.push(mean);
    }
    let per_candidate = (0..pop)
        .map(|c| costs[c * k..(c + 1) * k].iter().sum::<f32>() / k as f32)
        .collect();
    (per_candidate, path)
}

#[test]
fn the_split_rollout_matches_the_sequential_one_on_every_kernel_and_thread_count() {
    use rand::Rng;
    let layout = HistoryLayout::RELEASED;
    let mut rng0 = ChaCha8Rng::seed_from_u64(11);
    let mut model = ProbabilisticEnsemble::new(
        5,
        layout.feature_dim() + 1,
        vec![48, 48],
        3,
        Activation::Silu,
        || rng0.random(),
    )
    .with_latent(1);
    // Noise that matters: log-variances well inside the bounds.
    for b in &mut model.net.layers[2].bias {
        *b = -2.0;
    }
    let mut history = HistoryWindow::new(layout, [0.4, 0.45, 0.0005]);
    for s in 0..12 {
        let a = [0.1 * s as f32, -0.2, 0.05];
        history.push(a, [0.4 + 0.01 * s as f32, 0.45, 0.0005]);
    }
    let goals: Vec<[f32; 3]> = (0..=H)
        .map(|t| [0.45 + 0.01 * t as f32, 0.4, 5e-4])
        .collect();
    let cost = TrackingCost::default();
    let q = mbrl::model::gaussian::Gaussian {
        mean: vec![0.3],
        log_sigma: vec![-1.0],
    };
    // 7 × 3 = 21 particles over 5 members: slots without a particle in every member's tail.
    let (pop, k) = (7, 3);
    let seqs: Vec<f32> = (0..pop * H * 3)
        .map(|_| rng0.random_range(-1.0..1.0))
        .collect();
    let (want, want_path) =
        sequential_rollout(&model, &history, &q, &goals, &cost, &seqs, pop, k, 5);
    for kernel in Kernel::available() {
        let tolerance = if kernel.is_f32() { 1e-4 } else { 2e-2 };
        for threads in [1, 2, 3] {
            let mut scratch = RolloutScratch::new(&model, &history, pop, k, threads, kernel);
            let mut rng = ChaCha8Rng::seed_from_u64(5);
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
            let mut got = vec![0.0; pop];
            obj.evaluate(&seqs, &mut got);
            for (c, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - w).abs() <= tolerance * w.abs(),
                    "{kernel}, {threads} threads, candidate {c}: {g} vs {w}"
                );
            }
            for (t, (g, w)) in scratch.predicted_path().iter().zip(&want_path).enumerate() {
                for j in 0..3 {
                    assert!(
                        (g[j] - w[j]).abs() <= tolerance * (1e-3 + w[j].abs()),
                        "{kernel}, {threads} threads, step {t}: {g:?} vs {w:?}"
                    );
                }
            }
        }
    }
}
