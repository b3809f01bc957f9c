//! Controllers in closed loop with the simulator.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::history::HistoryLayout;
use mbrl::model::online_posterior::{InferenceConfig, OnlinePosterior};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::task_window::TaskWindow;
use mbrl::planning::cem::CemConfig;
use mbrl::planning::controllers::{
    Controller, ControllerKind, MpcController, PidController, PidGains,
};
use mbrl::planning::cost::TrackingCost;
use mbrl::planning::paths::{circle, Point};
use mbrl::planning::waypoints::WaypointFollower;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::{SimWorld, SimWorldParams};

mod common;
use common::{observe, trained_latent_model};

fn world(length_m: f64, start: [f64; 3], seed: u64) -> SimWorld {
    let mut p = SimWorldParams::default();
    p.drone.string_length_m = length_m;
    p.start_pos_m = start;
    let mut w = SimWorld::new(p, seed).unwrap();
    w.advance(Vector3::zeros(), 1.0, |_| {});
    w
}

#[test]
fn pid_tracks_a_step_in_the_image() {
    let mut w = world(0.30, [0.0, 0.0, 1.2], 3);
    let start = observe(&w, 0).unwrap();
    let goal: Point = [start[0] + 0.15, start[1] - 0.08, start[2]];
    let mut pid = PidController::new(PidGains::default());
    let mut errors = Vec::new();
    for k in 0..48u64 {
        let o = observe(&w, k);
        let c = pid.act(o, &[goal]);
        if let Some(o) = o {
            errors.push(((o[0] - goal[0]).powi(2) + (o[1] - goal[1]).powi(2)).sqrt() * 640.0);
        }
        w.advance(
            Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64),
            0.25,
            |_| {},
        );
    }
    let first = errors[0];
    let last = errors[errors.len() - 8..].iter().sum::<f32>() / 8.0;
    assert!(first > 100.0, "a real step: {first} px");
    assert!(
        last < 15.0,
        "settled within 15 px after 12 s: {last} px (errors {errors:?})"
    );
}

/// Mean pixel error over a circle, after its first waypoint is reached (or from the 8th tick).
fn fly_circle(
    controller: &mut dyn Controller,
    infer: Option<(&ProbabilisticEnsemble, HistoryLayout)>,
    ticks: u64,
    seed: u64,
) -> f32 {
    let mut w = world(0.30, [0.45, 0.0, 1.35], seed);
    let mut follower = WaypointFollower::new(circle(50, common_area(&w)), 0.05);
    let mut goals = [[0.0f32; 3]; 6];
    let mut errors = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Online inference from the transitions flown so far (the estimator's job).
    let mut posterior = infer.map(|(m, layout)| {
        let q = OnlinePosterior::new(m, 1, &InferenceConfig::default()).unwrap();
        (q, TaskWindow::new(layout, 400))
    });
    for k in 0..ticks {
        let o = observe(&w, k);
        follower.tick(o);
        follower.goals(&mut goals);
        if let (Some((model, _)), Some((q, window))) = (infer, posterior.as_mut()) {
            window.observe(k, o);
            q.fit(
                model,
                window.rows(),
                window.first_id(),
                &mut rng,
                25,
                std::time::Duration::MAX,
            );
            controller.set_latent(q.posterior());
        }
        let c = controller.act(o, &goals);
        if let Some((_, window)) = posterior.as_mut() {
            window.act(k, c);
        }
        if let Some(o) = o {
            if follower.started() || k >= 8 {
                let g = goals[0];
                errors.push(((o[0] - g[0]) * 640.0).hypot((o[1] - g[1]) * 480.0));
            }
        }
        w.advance(
            Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64),
            0.25,
            |_| {},
        );
    }
    errors.iter().sum::<f32>() / errors.len().max(1) as f32
}

fn common_area(w: &SimWorld) -> f32 {
    observe(w, 0).map_or(mbrl::planning::paths::DEFAULT_AREA, |o| o[2])
}

struct Fixed([f32; 3]);
impl Controller for Fixed {
    fn act(&mut self, _: Option<Point>, _: &[Point]) -> [f32; 3] {
        self.0
    }
    fn reset(&mut self) {}
}

struct Random(ChaCha8Rng);
impl Controller for Random {
    fn act(&mut self, _: Option<Point>, _: &[Point]) -> [f32; 3] {
        [
            self.0.random_range(-0.8..0.8),
            self.0.random_range(-0.8..0.8),
            self.0.random_range(-0.8..0.8),
        ]
    }
    fn reset(&mut self) {}
}

#[test]
fn the_latent_controller_flies_a_circle_better_than_zero_and_random_actions() {
    let layout = HistoryLayout::RELEASED;
    let (model, data) = trained_latent_model(layout, 5);
    let sigma = {
        let n = mbrl::model::normalizer::Normalizer::fit(&data.inputs, data.input_dim);
        [n.std[0], n.std[1], n.std[2]]
    };
    let cem = CemConfig {
        horizon: 5,
        action_dim: 3,
        lower: vec![-1.0; 3],
        upper: vec![1.0; 3],
        population: 100,
        elites: 10,
        iterations: 3,
        alpha: 0.1,
        seed: 1,
    };
    let cost = TrackingCost {
        obs_sigma: sigma,
        ..Default::default()
    };
    let mut mpc = MpcController::new(
        ControllerKind::Latent,
        model.clone(),
        layout,
        cem,
        5,
        2,
        cost,
        None,
        7,
    );
    let ticks = 48;
    let latent = fly_circle(&mut mpc, Some((&model, layout)), ticks, 11);
    let zero = fly_circle(&mut Fixed([0.0; 3]), None, ticks, 11);
    let random = fly_circle(&mut Random(ChaCha8Rng::seed_from_u64(5)), None, ticks, 11);
    assert!(
        latent < zero,
        "latent {latent:.1} px vs zero action {zero:.1} px"
    );
    assert!(
        latent < random,
        "latent {latent:.1} px vs random {random:.1} px"
    );
}
