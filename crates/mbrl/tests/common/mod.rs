//! Simulator episodes for the tests that need real flight data.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::history::{normalise_obs, transitions, HistoryLayout, Tick};
use mbrl::model::latent::{LatentMode, LatentTraining};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::trainer::{train, TrainConfig};
use mbrl::model::transitions::Transitions;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared_types::TrackState;
use sim::{ExplorerParams, NoiseStreams, RandomExplorer, SimWorld, SimWorldParams};

pub const LENGTHS: [f64; 2] = [0.18, 0.30];

/// `episodes` random-exploration episodes of `ticks` ticks with the string of `task`.
pub fn episodes(task: usize, episodes: u64, ticks: u64, seed: u64) -> Vec<(Vec<Tick>, u32)> {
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

/// The normalised observation of the world's latest frame, if tracked.
pub fn observe(world: &SimWorld, step: u64) -> Option<[f32; 3]> {
    let o = world.observation(step);
    matches!(o.track(), Some(TrackState::Stable | TrackState::Held))
        .then(|| normalise_obs(o.u_px, o.v_px, o.area_px))
}

/// A latent model (structured, labels −1 / +1) meta-trained on 16 episodes × 120 ticks of
/// each string, with its training data.
pub fn trained_latent_model(
    layout: HistoryLayout,
    members: usize,
) -> (ProbabilisticEnsemble, Transitions) {
    trained_latent_model_with(layout, members, vec![96, 96])
}

/// [`trained_latent_model`] with other hidden layers.
pub fn trained_latent_model_with(
    layout: HistoryLayout,
    members: usize,
    hidden: Vec<usize>,
) -> (ProbabilisticEnsemble, Transitions) {
    let mut eps = episodes(0, 16, 120, 1);
    eps.extend(episodes(1, 16, 120, 2));
    let data = transitions(layout, &eps);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut model = ProbabilisticEnsemble::new(
        members,
        layout.feature_dim() + 1,
        hidden,
        3,
        Activation::Silu,
        || rng.random(),
    )
    .with_latent(1);
    let cfg = TrainConfig {
        batch_size: 64,
        max_epochs: 30,
        patience: 30,
        elites: members,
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
    (model, data)
}
