//! On simulator data: a latent model meta-trained on 18 cm and 30 cm strings tells them apart
//! online from a few seconds of flight.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::history::{normalise_obs, transitions, HistoryLayout, Tick};
use mbrl::model::latent::{InferenceConfig, LatentMode, LatentPosterior, LatentTraining};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::trainer::{train, TrainConfig};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::TrackState;
use sim::{ExplorerParams, NoiseStreams, RandomExplorer, SimWorld, SimWorldParams};

const LENGTHS: [f64; 2] = [0.18, 0.30];

/// `episodes` random-exploration episodes of `ticks` ticks with the string of `task`.
fn episodes(task: usize, episodes: u64, ticks: u64, seed: u64) -> Vec<(Vec<Tick>, u32)> {
    (0..episodes)
        .map(|e| {
            let mut params = SimWorldParams::default();
            params.drone.string_length_m = LENGTHS[task];
            let s = seed * 1000 + e;
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            params.start_pos_m = [rng.random_range(-0.5..0.5), 0.0, rng.random_range(1.0..1.4)];
            let mut world = SimWorld::new(params, s).unwrap();
            world.advance(Vector3::zeros(), 1.0, |_| {});
            let mut explorer =
                RandomExplorer::new(ExplorerParams::default(), &NoiseStreams::new(s));
            let mut out = Vec::new();
            for k in 0..ticks {
                let o = world.observation(k);
                let c = explorer.next(&o);
                let tracked = matches!(o.track(), Some(TrackState::Stable | TrackState::Held));
                out.push(Tick {
                    obs: tracked.then(|| normalise_obs(o.u_px, o.v_px, o.area_px)),
                    action: [c[0] as f32, c[1] as f32, c[2] as f32],
                });
                world.advance(Vector3::new(c[0], c[1], c[2]), 0.25, |_| {});
            }
            (out, task as u32)
        })
        .collect()
}

#[test]
fn a_latent_model_tells_an_18_cm_from_a_30_cm_string_on_simulator_data() {
    let layout = HistoryLayout::RELEASED;
    let mut eps = episodes(0, 16, 120, 1);
    eps.extend(episodes(1, 16, 120, 2));
    let data = transitions(layout, &eps);
    assert!(data.rows() > 3500, "{} rows", data.rows());

    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut model = ProbabilisticEnsemble::new(
        3,
        layout.feature_dim() + 1,
        vec![96, 96],
        3,
        Activation::Silu,
        || rng.random(),
    )
    .with_latent(1);
    let cfg = TrainConfig {
        batch_size: 64,
        max_epochs: 30,
        patience: 30,
        elites: 3,
        latent: Some(LatentTraining {
            dims: 1,
            mode: LatentMode::Structured {
                labels: vec![vec![-1.0], vec![1.0]],
            },
            beta: 0.1,
        }),
        ..Default::default()
    };
    train(&mut model, &data, &cfg, |_| {}).unwrap();

    // Online: about 8 s of flight (32 transitions) of each string, never seen in training.
    for task in [0usize, 1] {
        let window = transitions(layout, &episodes(task, 1, 33, 90 + task as u64));
        let mut q = LatentPosterior::new(
            &model,
            1,
            InferenceConfig {
                lr: 0.05,
                ..Default::default()
            },
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            q.step(&model, &window, &mut rng);
        }
        let z = q.q.mean[0];
        let label = if task == 0 { -1.0 } else { 1.0 };
        assert!(
            z * label > 0.3,
            "{} cm string: inferred z = {z}, label {label}",
            LENGTHS[task] * 100.0
        );
    }
}
