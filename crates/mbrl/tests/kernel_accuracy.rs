//! The bf16 kernel's plans against the f32 kernel's, on planner inputs recorded from a
//! closed-loop flight of the simulator with a trained latent model of the planner's shape
//! (3 × 200 SiLU, so two of its layers run in bf16): at every recorded tick both plan from
//! the same input, optimiser seed and sampling stream with the `default` preset, and the
//! chosen first action and the plan's cost must agree.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::inference::kernel::Kernel;
use mbrl::model::gaussian::Gaussian;
use mbrl::model::history::{HistoryLayout, HistoryWindow};
use mbrl::model::online_posterior::{InferenceConfig, OnlinePosterior};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::task_window::TaskWindow;
use mbrl::planning::cem::{CemConfig, CemOptimizer};
use mbrl::planning::controllers::{Controller, ControllerKind, MpcController};
use mbrl::planning::cost::TrackingCost;
use mbrl::planning::model_objective::{ModelObjective, RolloutScratch};
use mbrl::planning::paths::{circle, Point};
use mbrl::planning::waypoints::WaypointFollower;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::{SimWorld, SimWorldParams};

mod common;
use common::{observe, trained_latent_model_with};

/// What the planner saw at one tick.
struct Recorded {
    history: HistoryWindow,
    goals: [Point; 6],
    latent: Gaussian,
    previous: [f32; 3],
}

fn cem(seed: u64) -> CemConfig {
    // The plan_step `default` preset (the mission's).
    CemConfig {
        horizon: 5,
        action_dim: 3,
        lower: vec![-1.0; 3],
        upper: vec![1.0; 3],
        population: 200,
        elites: 20,
        iterations: 4,
        alpha: 0.1,
        seed,
    }
}

/// Flies a circle with the f32 planner and online inference, recording each planned tick.
fn record(model: &ProbabilisticEnsemble, cost: &TrackingCost, ticks: u64) -> Vec<Recorded> {
    let layout = HistoryLayout::RELEASED;
    let mut p = SimWorldParams::default();
    p.drone.string_length_m = 0.30;
    p.start_pos_m = [0.45, 0.0, 1.35];
    let mut w = SimWorld::new(p, 11).unwrap();
    w.advance(Vector3::zeros(), 1.0, |_| {});
    let area = observe(&w, 0).map_or(mbrl::planning::paths::DEFAULT_AREA, |o| o[2]);
    let mut follower = WaypointFollower::new(circle(50, area), 0.05);
    let mut mpc = MpcController::new(
        ControllerKind::Latent,
        model.clone(),
        layout,
        cem(1),
        5,
        2,
        cost.clone(),
        None,
        7,
    );
    mpc.kernel = Kernel::Avx512;
    let mut q = OnlinePosterior::new(model, 1, &InferenceConfig::default()).unwrap();
    let mut window = TaskWindow::new(layout, 400);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut history, mut last) = (None::<HistoryWindow>, [0.0f32; 3]);
    let mut out = Vec::new();
    let mut goals = [[0.0f32; 3]; 6];
    for k in 0..ticks {
        let o = observe(&w, k);
        follower.tick(o);
        follower.goals(&mut goals);
        window.observe(k, o);
        q.fit(
            model,
            window.rows(),
            window.first_id(),
            &mut rng,
            25,
            std::time::Duration::MAX,
        );
        mpc.set_latent(q.posterior());
        // The controller's own history: pushed with the last command and what was seen.
        match (&mut history, o) {
            (Some(h), o) => h.push(last, o.unwrap_or(h.current())),
            (None, Some(o)) => history = Some(HistoryWindow::new(layout, o)),
            (None, None) => {}
        }
        if let (Some(h), Some(_)) = (&history, o) {
            out.push(Recorded {
                history: h.clone(),
                goals,
                latent: q.posterior().clone(),
                previous: last,
            });
        }
        let c = mpc.act(o, &goals);
        window.act(k, c);
        last = c;
        w.advance(
            Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64),
            0.25,
            |_| {},
        );
    }
    out
}

/// One cold plan of `r` on `kernel`: (first action, plan cost).
fn plan(
    model: &ProbabilisticEnsemble,
    cost: &TrackingCost,
    r: &Recorded,
    kernel: Kernel,
    seed: u64,
) -> ([f32; 3], f32) {
    let mut opt = CemOptimizer::new(cem(seed));
    let mut scratch = RolloutScratch::new(model, &r.history, 200, 5, 2, kernel);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
    let mut obj = ModelObjective {
        model,
        history: &r.history,
        latent: Some(&r.latent),
        goals: &r.goals,
        cost,
        previous_action: r.previous,
        scratch: &mut scratch,
        rng: &mut rng,
    };
    let outcome = opt.optimize(&mut obj, None);
    let s = opt.solution();
    ([s[0], s[1], s[2]], outcome.cost)
}

#[test]
fn bf16_plans_agree_with_f32_plans_on_recorded_planner_inputs() {
    if Kernel::Avx512Bf16.missing_feature().is_some() {
        println!("no AVX512-BF16 on this CPU: nothing to compare");
        return;
    }
    let layout = HistoryLayout::RELEASED;
    let (model, data) = trained_latent_model_with(layout, 5, vec![200, 200, 200]);
    let n = mbrl::model::normalizer::Normalizer::fit(&data.inputs, data.input_dim);
    let cost = TrackingCost {
        obs_sigma: [n.std[0], n.std[1], n.std[2]],
        ..Default::default()
    };
    let recorded = record(&model, &cost, 40);
    assert!(recorded.len() >= 30, "{} planned ticks", recorded.len());
    let gap = |a: [f32; 3], b: [f32; 3]| (0..3).map(|j| (a[j] - b[j]).abs()).fold(0.0, f32::max);
    let (mut bf16, mut f32s, mut seeds, mut worst_cost) =
        (Vec::new(), Vec::new(), Vec::new(), 0.0f32);
    for (i, r) in recorded.iter().enumerate() {
        let seed = 100 + i as u64;
        let (a32, c32) = plan(&model, &cost, r, Kernel::Avx512, seed);
        let (a16, c16) = plan(&model, &cost, r, Kernel::Avx512Bf16, seed);
        // Yardsticks: another f32 kernel (other rounding), and the f32 plan from the next
        // seed (the optimiser's own spread).
        let (a2, _) = plan(&model, &cost, r, Kernel::Avx2, seed);
        let (anext, _) = plan(&model, &cost, r, Kernel::Avx512, seed + 1);
        let dc = (c32 - c16).abs() / c32.abs().max(1e-6);
        worst_cost = worst_cost.max(dc);
        bf16.push(gap(a32, a16));
        f32s.push(gap(a32, a2));
        seeds.push(gap(a32, anext));
        println!(
            "tick {i}: first action Δ bf16 {:.4}, avx2 {:.4}, next seed {:.4}; cost {c32:.4} vs {c16:.4} ({:.3} %)",
            bf16[i], f32s[i], seeds[i], 100.0 * dc
        );
    }
    let n = recorded.len() as f32;
    let within = bf16.iter().filter(|&&d| d <= 0.02).count() as f32 / n;
    let worst = bf16.iter().copied().fold(0.0, f32::max);
    let spread = seeds.iter().sum::<f32>() / n;
    println!(
        "{n} ticks: bf16 first action within 0.02 at {:.0} % (worst {worst:.4}); f32 kernels worst {:.2e}; \
         seed-to-seed spread mean {spread:.4}; plan cost worst {:.3} %",
        100.0 * within,
        f32s.iter().copied().fold(0.0, f32::max),
        100.0 * worst_cost
    );
    // The cost agrees everywhere. The first action is the mean of the elites, so where two
    // candidates' costs are nearly tied at the elite boundary, bf16's rounding can swap them
    // and move the mean by a fraction of the sampling spread: the 0.02 holds at most
    // ticks, and the worst is well inside the optimiser's own seed-to-seed spread.
    assert!(
        worst_cost <= 0.01,
        "plan cost differs by {:.3} %",
        100.0 * worst_cost
    );
    assert!(
        within >= 0.8,
        "first action within 0.02 at only {:.0} % of ticks",
        100.0 * within
    );
    assert!(
        worst <= 0.5 * spread,
        "first action differs by {worst} (seed spread {spread})"
    );
    assert!(
        f32s.iter().all(|&d| d <= 1e-4),
        "the f32 kernels disagree: {f32s:?}"
    );
}
