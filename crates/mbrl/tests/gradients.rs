//! Every analytic gradient of the ensemble and its head against central finite differences.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::ensemble_mlp::{Activation, EnsembleMlp, EnsembleShape, Workspace};
use mbrl::model::gaussian_nll::{gaussian_nll, LogVarBounds};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MEMBERS: usize = 2;
const ROWS: usize = 5;
const IN: usize = 4;
const D: usize = 2;

struct Problem {
    net: EnsembleMlp,
    bounds: LogVarBounds,
    input: Vec<f32>,
    target: Vec<f32>,
}

fn problem(activation: Activation) -> Problem {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let shape = EnsembleShape {
        members: MEMBERS,
        input_dim: IN,
        hidden: vec![6, 5],
        output_dim: 2 * D,
        activation,
    };
    let mut net = EnsembleMlp::init(shape, || rng.random::<f32>());
    for l in &mut net.layers {
        for b in &mut l.bias {
            *b = rng.random_range(-0.3..0.3);
        }
    }
    let mut bounds = LogVarBounds::initial(D);
    // Bounds near the raw values so that both soft limits bend the log-variance.
    bounds.max = vec![0.3, 0.1];
    bounds.min = vec![-0.4, -0.6];
    let input = (0..MEMBERS * ROWS * IN)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let target = (0..MEMBERS * ROWS * D)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    Problem {
        net,
        bounds,
        input,
        target,
    }
}

fn loss(p: &Problem, input: &[f32]) -> f64 {
    let mut ws = Workspace::new(p.net.shape(), ROWS);
    p.net.forward(input, &mut ws);
    let mut d_out = vec![0.0; ws.output().len()];
    let mut d_b = LogVarBounds::zeros(D);
    f64::from(gaussian_nll(
        ws.output(),
        &p.target,
        MEMBERS,
        &p.bounds,
        &mut d_out,
        &mut d_b,
    ))
}

struct Analytic {
    grads: EnsembleMlp,
    d_bounds: LogVarBounds,
    d_input: Vec<f32>,
}

fn analytic(p: &Problem) -> Analytic {
    let mut ws = Workspace::new(p.net.shape(), ROWS);
    p.net.forward(&p.input, &mut ws);
    let mut d_out = vec![0.0; ws.output().len()];
    let mut d_bounds = LogVarBounds::zeros(D);
    gaussian_nll(
        ws.output(),
        &p.target,
        MEMBERS,
        &p.bounds,
        &mut d_out,
        &mut d_bounds,
    );
    let mut grads = EnsembleMlp::zeros(p.net.shape().clone());
    let mut d_input = vec![0.0; p.input.len()];
    p.net
        .backward(&mut ws, &d_out, Some(&mut grads), Some(&mut d_input));
    Analytic {
        grads,
        d_bounds,
        d_input,
    }
}

fn check(name: &str, analytic: f32, numeric: f64) {
    let (a, n) = (f64::from(analytic), numeric);
    let tol = 2e-3 + 2e-2 * n.abs().max(a.abs());
    assert!(
        (a - n).abs() <= tol,
        "{name}: analytic {a:e} vs numeric {n:e}"
    );
}

/// Central difference of the loss when `poke` moves one parameter by ±h.
fn numeric(p: &mut Problem, mut poke: impl FnMut(&mut Problem, f32)) -> f64 {
    let h = 2e-3f32;
    poke(p, h);
    let up = loss(p, &p.input.clone());
    poke(p, -2.0 * h);
    let down = loss(p, &p.input.clone());
    poke(p, h);
    (up - down) / (2.0 * f64::from(h))
}

fn check_all(activation: Activation) {
    let mut p = problem(activation);
    let a = analytic(&p);
    for li in 0..p.net.layers.len() {
        let n_w = p.net.layers[li].weights.len();
        for i in (0..n_w).step_by(3) {
            let g = numeric(&mut p, |p, h| p.net.layers[li].weights[i] += h);
            check(
                &format!("layer {li} weight {i}"),
                a.grads.layers[li].weights[i],
                g,
            );
        }
        for i in 0..p.net.layers[li].bias.len() {
            let g = numeric(&mut p, |p, h| p.net.layers[li].bias[i] += h);
            check(
                &format!("layer {li} bias {i}"),
                a.grads.layers[li].bias[i],
                g,
            );
        }
    }
    for j in 0..D {
        let g = numeric(&mut p, |p, h| p.bounds.max[j] += h);
        check(&format!("max log-variance {j}"), a.d_bounds.max[j], g);
        let g = numeric(&mut p, |p, h| p.bounds.min[j] += h);
        check(&format!("min log-variance {j}"), a.d_bounds.min[j], g);
    }
    for i in 0..p.input.len() {
        let g = numeric(&mut p, |p, h| p.input[i] += h);
        check(&format!("input {i}"), a.d_input[i], g);
    }
}

#[test]
fn weight_bias_bound_and_input_gradients_match_finite_differences_with_silu() {
    check_all(Activation::Silu);
}

#[test]
fn weight_bias_bound_and_input_gradients_match_finite_differences_with_relu() {
    check_all(Activation::Relu);
}

#[test]
fn a_frozen_network_gives_the_same_input_gradient_without_weight_gradients() {
    let p = problem(Activation::Silu);
    let full = analytic(&p);
    let mut ws = Workspace::new(p.net.shape(), ROWS);
    p.net.forward(&p.input, &mut ws);
    let mut d_out = vec![0.0; ws.output().len()];
    let mut d_b = LogVarBounds::zeros(D);
    gaussian_nll(
        ws.output(),
        &p.target,
        MEMBERS,
        &p.bounds,
        &mut d_out,
        &mut d_b,
    );
    let mut d_input = vec![0.0; p.input.len()];
    p.net.backward(&mut ws, &d_out, None, Some(&mut d_input));
    assert_eq!(d_input, full.d_input);
}

#[test]
fn members_are_independent() {
    // Changing member 1's weights leaves member 0's output alone.
    let mut p = problem(Activation::Silu);
    let mut ws = Workspace::new(p.net.shape(), ROWS);
    p.net.forward(&p.input, &mut ws);
    let before = ws.output().to_vec();
    let per_member = ROWS * 2 * D;
    let n = p.net.layers[0].weights.len() / MEMBERS;
    for w in &mut p.net.layers[0].weights[n..] {
        *w += 0.5;
    }
    p.net.forward(&p.input, &mut ws);
    assert_eq!(&ws.output()[..per_member], &before[..per_member]);
    assert_ne!(&ws.output()[per_member..], &before[per_member..]);
}
