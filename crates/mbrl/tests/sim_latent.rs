//! On simulator data: a latent model meta-trained on 18 cm and 30 cm strings tells them apart
//! online from a few seconds of flight.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use mbrl::model::gaussian::Gaussian;
use mbrl::model::history::{transitions, HistoryLayout, Tick};
use mbrl::model::online_posterior::{InferenceConfig, InferenceMethod, OnlinePosterior};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::task_window::TaskWindow;
use mbrl::model::variational_posterior::VariationalPosterior;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod common;
use common::{episodes, trained_latent_model, LENGTHS};

#[test]
fn a_latent_model_tells_an_18_cm_from_a_30_cm_string_on_simulator_data() {
    let layout = HistoryLayout::RELEASED;
    let (model, data) = trained_latent_model(layout, 3);
    assert!(data.rows() > 3500, "{} rows", data.rows());

    // Online: about 8 s of flight (32 transitions) of each string, never seen in training.
    for task in [0usize, 1] {
        let window = transitions(layout, &episodes(task, 1, 33, 90 + task as u64));
        let mut q = VariationalPosterior::new(&model, 1, &InferenceConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            q.step(&model, &window, 0, &mut rng);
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

/// Replays `episode` tick by tick as the estimator does (the window, 25 variational steps a
/// tick) beside the grid; returns (variational, grid) posteriors after each tick.
fn replay(
    model: &ProbabilisticEnsemble,
    layout: HistoryLayout,
    episode: &[Tick],
) -> Vec<(Gaussian, Gaussian)> {
    let cfg = InferenceConfig::default();
    let mut v = OnlinePosterior::new(model, 1, &cfg).unwrap();
    let grid_cfg = InferenceConfig {
        method: InferenceMethod::Grid,
        grid_points: 601,
        ..cfg
    };
    let mut g = OnlinePosterior::new(model, 1, &grid_cfg).unwrap();
    let mut window = TaskWindow::new(layout, 400);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut out = Vec::new();
    for (k, t) in episode.iter().enumerate() {
        window.observe(k as u64, t.obs);
        let (rows, first) = (window.rows(), window.first_id());
        v.fit(model, rows, first, &mut rng, 25, Duration::MAX);
        g.fit(model, rows, first, &mut rng, 25, Duration::MAX);
        out.push((v.posterior().clone(), g.posterior().clone()));
        window.act(k as u64, t.action);
    }
    out
}

/// The method's inference tracks the exact posterior tick by tick on flights the model has
/// not seen: what is left between the estimate and the label is the model's (this small
/// model's exact posterior strays up to 0.7 from the label on some flights).
#[test]
fn online_inference_tracks_the_exact_posterior_on_unseen_flights_and_tells_the_strings_apart() {
    let layout = HistoryLayout::RELEASED;
    let (model, _) = trained_latent_model(layout, 3);
    for task in [0usize, 1] {
        let label = if task == 0 { -1.0 } else { 1.0 };
        for (e, (episode, _)) in episodes(task, 2, 60, 70 + task as u64).iter().enumerate() {
            let trace = replay(&model, layout, episode);
            let cm = LENGTHS[task] * 100.0;
            // From 5 s (20 ticks) on: every tick's mean within 0.15 of the exact one.
            for (k, (v, g)) in trace.iter().enumerate().skip(20) {
                assert!(
                    (v.mean[0] - g.mean[0]).abs() < 0.15,
                    "{cm} cm, flight {e}, tick {k}: variational {v:?}, grid {g:?}"
                );
            }
            // σ within 30 % of the exact one, on average over the ticks from 5 s (Adam's
            // steps make one tick's σ jitter).
            let late = &trace[20..];
            let ratio = late
                .iter()
                .map(|(v, g)| (v.sigma(0) / g.sigma(0)).ln())
                .sum::<f32>()
                / late.len() as f32;
            assert!(
                (0.7f32.ln()..1.3f32.ln()).contains(&ratio),
                "{cm} cm, flight {e}: σ variational / grid {}",
                ratio.exp()
            );
            // The strings told apart: on average over the last 10 s, well on the label's side.
            let side = late.iter().map(|(v, _)| v.mean[0] * label).sum::<f32>() / late.len() as f32;
            assert!(side > 0.5, "{cm} cm, flight {e}: mean z · label {side}");
        }
    }
}
