//! On simulator data: a latent model meta-trained on 18 cm and 30 cm strings tells them apart
//! online from a few seconds of flight.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::history::{transitions, HistoryLayout};
use mbrl::model::latent::{InferenceConfig, LatentPosterior};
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
