//! Time of one online latent-inference step (forward + input-gradient backward through the
//! frozen reference ensemble, Adam on μ, log σ) at minibatch 16 (released) and 300.
//!
//! `cargo run --release -p mbrl --example latent_step`
//!
//! Prints a table and, last, `BENCH latent_step batch16_us=… batch300_us=…` (p50).

use std::time::Instant;

use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::online_posterior::InferenceConfig;
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::transitions::Transitions;
use mbrl::model::variational_posterior::VariationalPosterior;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let model = ProbabilisticEnsemble::new(5, 67, vec![200, 200, 200], 3, Activation::Silu, || {
        rng.random()
    })
    .with_latent(1);
    let rows = 1000;
    let window = Transitions {
        inputs: (0..rows * 66)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        targets: (0..rows * 3)
            .map(|_| rng.random_range(-0.01..0.01))
            .collect(),
        input_dim: 66,
        target_dim: 3,
        tasks: Vec::new(),
        episodes: Vec::new(),
    };
    println!("latent_step: 5 members, 67 -> 200 -> 200 -> 200 -> 6, one thread");
    println!(
        "{:>8} {:>10} {:>10} {:>14}",
        "batch", "p50 us", "p99 us", "steps in 0.1 s"
    );
    let mut p50s = Vec::new();
    for batch in [16usize, 300] {
        let mut q = VariationalPosterior::new(
            &model,
            1,
            &InferenceConfig {
                batch,
                ..Default::default()
            },
        );
        let mut us = Vec::new();
        for i in 0..300 {
            let t = Instant::now();
            q.step(&model, &window, 0, &mut rng);
            if i >= 20 {
                us.push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        us.sort_by(f64::total_cmp);
        let (p50, p99) = (us[us.len() / 2], us[us.len() * 99 / 100]);
        println!("{batch:>8} {p50:>10.1} {p99:>10.1} {:>14.0}", 1e5 / p50);
        p50s.push(p50);
    }
    println!(
        "BENCH latent_step batch16_us={:.1} batch300_us={:.1}",
        p50s[0], p50s[1]
    );
}
