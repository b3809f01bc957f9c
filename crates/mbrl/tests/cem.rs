//! CEM on problems with known answers.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use mbrl::planning::cem::{CemConfig, CemOptimizer};
use mbrl::planning::random_shooting::RandomShooting;
use nalgebra::{DMatrix, DVector};

const H: usize = 5;
const B: f32 = 0.5; // x_{t+1} = x_t + B a_t
const R: f32 = 0.1; // action weight
const X0: f32 = 0.0;
const GOAL: f32 = 1.2;

/// Cost of a scalar linear system: Σ_t (x_{t+1} − g)² + R a_t².
fn lq_cost(seqs: &[f32], costs: &mut [f32]) {
    for (k, c) in costs.iter_mut().enumerate() {
        let a = &seqs[k * H..(k + 1) * H];
        let mut x = X0;
        let mut cost = 0.0;
        for &at in a {
            x += B * at;
            cost += (x - GOAL).powi(2) + R * at * at;
        }
        *c = cost;
    }
}

/// The exact minimiser: the cost is ‖L a − (g − x0)·1‖² + R‖a‖² with L lower-triangular of
/// B, so a* = (LᵀL + R I)⁻¹ Lᵀ (g − x0)·1.
fn analytic() -> Vec<f64> {
    let l = DMatrix::from_fn(H, H, |i, j| if j <= i { f64::from(B) } else { 0.0 });
    let rhs = DVector::from_element(H, f64::from(GOAL - X0));
    let lhs = l.transpose() * &l + DMatrix::identity(H, H) * f64::from(R);
    let a = lhs.lu().solve(&(l.transpose() * rhs)).unwrap();
    a.iter().copied().collect()
}

fn config(population: usize, iterations: u32, seed: u64) -> CemConfig {
    CemConfig {
        horizon: H,
        action_dim: 1,
        lower: vec![-3.0],
        upper: vec![3.0],
        population,
        elites: population / 10,
        iterations,
        alpha: 0.1,
        seed,
    }
}

#[test]
fn the_first_action_matches_the_analytic_optimum_of_a_linear_quadratic_problem() {
    let best = analytic();
    assert!(
        best.iter().all(|a| a.abs() < 3.0),
        "the optimum is inside the bounds: {best:?}"
    );
    let mut cem = CemOptimizer::new(config(500, 10, 1));
    let out = cem.optimize(&mut lq_cost, None);
    assert_eq!(out.iterations, 10);
    let a0 = f64::from(cem.solution()[0]);
    assert!(
        (a0 - best[0]).abs() < 0.03,
        "first action {a0} vs analytic {}",
        best[0]
    );
    let mut c = [0.0];
    lq_cost(cem.solution(), &mut c);
    let mut c_best = [0.0];
    lq_cost(
        &best.iter().map(|&a| a as f32).collect::<Vec<_>>(),
        &mut c_best,
    );
    assert!(c[0] < c_best[0] * 1.01, "{} vs optimum {}", c[0], c_best[0]);
}

#[test]
fn the_bounds_hold_when_the_optimum_lies_beyond_them() {
    // A goal out of reach: every action goes to the upper bound, never past it.
    let mut cem = CemOptimizer::new(config(200, 15, 2));
    cem.optimize(
        &mut |s: &[f32], c: &mut [f32]| {
            for (k, c) in c.iter_mut().enumerate() {
                *c = s[k * H..(k + 1) * H]
                    .iter()
                    .map(|a| (a - 5.0).powi(2))
                    .sum();
            }
        },
        None,
    );
    assert!(
        cem.solution().iter().all(|&a| a <= 3.0 && a > 2.8),
        "{:?}",
        cem.solution()
    );
}

#[test]
fn a_warm_start_reaches_a_lower_cost_with_the_same_iterations() {
    // Plan, then plan the next tick: the shifted solution starts near the answer.
    let mut cold_costs = Vec::new();
    let mut warm_costs = Vec::new();
    for seed in 0..8 {
        let mut warm = CemOptimizer::new(config(60, 2, seed));
        warm.optimize(&mut lq_cost, None);
        warm.shift();
        let w = warm.optimize(&mut lq_cost, None);
        let mut cold = CemOptimizer::new(config(60, 2, seed + 100));
        let c = cold.optimize(&mut lq_cost, None);
        warm_costs.push(w.cost);
        cold_costs.push(c.cost);
    }
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    assert!(
        mean(&warm_costs) < mean(&cold_costs),
        "warm {warm_costs:?} cold {cold_costs:?}"
    );
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let run = |seed| {
        let mut cem = CemOptimizer::new(config(100, 4, seed));
        cem.optimize(&mut lq_cost, None);
        cem.solution().to_vec()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn an_expired_deadline_returns_the_last_completed_answer() {
    let mut cem = CemOptimizer::new(config(100, 50, 1));
    let out = cem.optimize(&mut lq_cost, Some(Instant::now()));
    assert!(out.budget_exhausted);
    assert_eq!(out.iterations, 0);
    assert!(
        cem.solution().iter().all(|&a| a == 0.0),
        "the warm start, untouched"
    );
    // A slow objective and a short budget stop early but give a finite answer.
    let mut slow = |s: &[f32], c: &mut [f32]| {
        std::thread::sleep(Duration::from_millis(5));
        lq_cost(s, c)
    };
    let out = cem.optimize(&mut slow, Some(Instant::now() + Duration::from_millis(30)));
    assert!(
        out.budget_exhausted && out.iterations >= 1 && out.iterations < 50,
        "{out:?}"
    );
    assert!(cem.solution().iter().all(|a| a.is_finite()));
}

#[test]
fn nan_costs_never_become_elites() {
    let mut cem = CemOptimizer::new(config(100, 5, 3));
    cem.optimize(
        &mut |s: &[f32], c: &mut [f32]| {
            lq_cost(s, c);
            for (k, c) in c.iter_mut().enumerate() {
                if s[k * H] > 0.0 {
                    *c = f32::NAN; // every sequence that starts positive "diverges"
                }
            }
        },
        None,
    );
    assert!(cem.solution()[0] <= 0.0, "{:?}", cem.solution());
}

#[test]
fn random_shooting_finds_a_reasonable_plan_and_cem_a_better_one() {
    let best = analytic();
    let mut rs = RandomShooting::new(config(500, 10, 1));
    let r = rs.optimize(&mut lq_cost, None);
    let mut cem = CemOptimizer::new(config(500, 10, 1));
    cem.optimize(&mut lq_cost, None);
    let mut c = [0.0];
    lq_cost(cem.solution(), &mut c);
    assert!(c[0] <= r.cost, "CEM {} vs random shooting {}", c[0], r.cost);
    let mut idle = [0.0];
    lq_cost(&[0.0; H], &mut idle);
    assert!(
        r.cost < idle[0] / 2.0,
        "random shooting {} vs doing nothing {}",
        r.cost,
        idle[0]
    );
    assert!(best[0] > 0.0);
}
