//! Reference paths, waypoint logic and the tracking cost.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::planning::cost::{KeepOut, TrackingCost};
use mbrl::planning::paths::{circle, figure8, hover, sine, square, Point, DEFAULT_AREA};
use mbrl::planning::waypoints::WaypointFollower;

#[test]
fn the_paths_have_the_method_s_shapes_and_sizes() {
    let s = square(14, DEFAULT_AREA);
    assert_eq!(s.points.len(), 56);
    let us: Vec<f32> = s.points.iter().map(|p| p[0]).collect();
    let (lo, hi) = (
        us.iter().cloned().fold(1.0, f32::min),
        us.iter().cloned().fold(0.0, f32::max),
    );
    assert!((hi - lo - 0.5).abs() < 1e-6, "side 0.5");
    let c = circle(50, DEFAULT_AREA);
    assert_eq!(c.points.len(), 50);
    for p in &c.points {
        let r = ((p[0] - 0.5).powi(2) + (p[1] - 0.35).powi(2)).sqrt();
        assert!((r - 0.25).abs() < 1e-5);
    }
    let f = figure8(80, DEFAULT_AREA);
    assert_eq!(f.points.len(), 80);
    let areas: Vec<f32> = f.points.iter().map(|p| p[2] / DEFAULT_AREA).collect();
    let (amin, amax) = (
        areas.iter().cloned().fold(9.0, f32::min),
        areas.iter().cloned().fold(0.0, f32::max),
    );
    // The released figure-8: area ×(0.55…2.4), u side to side twice a lap, v constant.
    assert!(
        (amax - 2.40).abs() < 0.01 && (amin - 0.545).abs() < 0.01,
        "area ×0.55…2.4: {amin}..{amax}"
    );
    assert!(f.points.iter().all(|p| p[1] == 0.5), "constant v");
    let crossings = f
        .points
        .windows(2)
        .filter(|w| (w[0][0] - 0.5).signum() != (w[1][0] - 0.5).signum())
        .count();
    assert!(
        (3..=5).contains(&crossings),
        "u crosses the centre {crossings} times"
    );
    for p in s
        .points
        .iter()
        .chain(&c.points)
        .chain(&f.points)
        .chain(&sine(40, DEFAULT_AREA).points)
    {
        assert!(
            (0.0..=1.0).contains(&p[0]) && (0.0..=1.0).contains(&p[1]),
            "inside the image: {p:?}"
        );
    }
}

#[test]
fn waypoints_wait_for_the_first_then_advance_one_per_seen_tick() {
    let mut w = WaypointFollower::new(circle(50, DEFAULT_AREA), 0.03);
    let first = w.path().points[0];
    let mut goals: [Point; 3] = [[0.0; 3]; 3];
    w.tick(Some([0.2, 0.2, DEFAULT_AREA]));
    w.tick(None);
    assert!(!w.started());
    w.goals(&mut goals);
    assert_eq!(
        goals, [first; 3],
        "before the start every goal is the first waypoint"
    );
    w.tick(Some([first[0] + 0.02, first[1], first[2]]));
    assert!(w.started());
    assert_eq!(w.index(), 0);
    w.tick(Some([0.9, 0.9, 0.0])); // wherever the payload is, the path moves on
    w.goals(&mut goals);
    assert_eq!(
        goals,
        [w.path().points[1], w.path().points[2], w.path().points[3]]
    );
    // Blind ticks (the planner hovers) stop the path's clock; it resumes where it was.
    for _ in 0..8 {
        w.tick(None);
    }
    assert_eq!(w.index(), 1);
    // A closed path wraps around; an open one stops at its end.
    let seen = Some([0.5, 0.5, DEFAULT_AREA]);
    for _ in 0..60 {
        w.tick(seen);
    }
    w.goals(&mut goals);
    assert_eq!(goals[0], w.path().points[61 % 50]);
    let mut o = WaypointFollower::new(sine(5, DEFAULT_AREA), 1.0);
    o.tick(Some([0.2, 0.5, DEFAULT_AREA]));
    for _ in 0..10 {
        o.tick(seen);
    }
    assert!(o.finished());
    o.goals(&mut goals);
    assert_eq!(goals, [*o.path().points.last().unwrap(); 3]);
    let h = hover([0.5, 0.5, DEFAULT_AREA]);
    assert_eq!(h.points.len(), 1);
}

#[test]
fn the_tracking_cost_scales_by_sigma_and_penalises_obstacles_and_leaving_the_frame() {
    let cost = TrackingCost {
        obs_sigma: [0.1, 0.2, 1e-4],
        keep_out: Some(KeepOut {
            u_min: 0.4,
            u_max: 0.6,
            v_min: 0.4,
            v_max: 0.6,
        }),
        ..Default::default()
    };
    let g = [0.3, 0.3, 1e-3];
    assert_eq!(cost.step(&g, &g), 0.0);
    // 0.1 off in u is one sigma: mean over 3 dims → 1/3.
    assert!((cost.step(&[0.4 - 0.001, 0.3, 1e-3], &g) - (0.099 / 0.1) / 3.0).abs() < 1e-4);
    let inside = cost.step(&[0.5, 0.5, 1e-3], &g);
    assert!(inside > 10.0, "keep-out penalty: {inside}");
    assert!(cost.step(&[1.2, 0.3, 1e-3], &g) > 10.0, "out of frame");
    let smooth = TrackingCost {
        action_weight: 1.0,
        smoothness_weight: 2.0,
        ..Default::default()
    };
    // a = [1], then [0]: magnitude 1 + 0, change from previous 0 → 1 → 0: 2·(1 + 1).
    assert_eq!(smooth.actions(&[1.0, 0.0], &[0.0]), 1.0 + 4.0);
    assert_eq!(TrackingCost::default().actions(&[1.0, 0.0], &[0.0]), 0.0);
}

#[test]
fn the_obstacle_detour_clears_its_keep_out_region() {
    use mbrl::planning::paths::obstacle_detour;
    let (path, k) = obstacle_detour(40, DEFAULT_AREA);
    let cost = TrackingCost {
        keep_out: Some(k),
        ..Default::default()
    };
    for p in &path.points {
        assert!(cost.step(p, p) < 1.0, "waypoint {p:?} inside the obstacle");
    }
    // The straight line would not have.
    assert!(cost.step(&[0.5, 0.5, DEFAULT_AREA], &[0.5, 0.5, DEFAULT_AREA]) > 1.0);
}

#[test]
fn the_pickup_schedule_names_its_events_at_segment_starts() {
    use mbrl::planning::paths::{moving_target, pickup_carry_dropoff, schedule_at, ScheduleEvent};
    let s = pickup_carry_dropoff(circle(50, DEFAULT_AREA), 40, DEFAULT_AREA);
    assert_eq!(schedule_at(&s, 0), Some((0, None)));
    assert_eq!(schedule_at(&s, 40), Some((1, Some(ScheduleEvent::Pickup))));
    assert_eq!(schedule_at(&s, 41), Some((1, None)));
    assert_eq!(schedule_at(&s, 80), Some((2, Some(ScheduleEvent::Dropoff))));
    assert_eq!(schedule_at(&s, 120), None);
    let m = moving_target(100, DEFAULT_AREA);
    assert_eq!(m.points.len(), 100);
    assert_ne!(m.points[0], m.points[10], "the target moves");
    use mbrl::planning::controllers::ControllerKind;
    for k in ControllerKind::ALL {
        assert_eq!(ControllerKind::from_name(k.name()), Some(k));
    }
    assert_eq!(ControllerKind::from_name("lqr"), None);
}

#[test]
fn a_rejoining_follower_carries_on_from_the_waypoint_nearest_the_payload() {
    let mut w = WaypointFollower::new(circle(50, DEFAULT_AREA), 0.03);
    let near = w.path().points[17];
    w.rejoin([near[0] + 0.005, near[1] - 0.005, near[2]]);
    assert!(w.started());
    assert_eq!(w.index(), 17);
    let mut goals: [Point; 2] = [[0.0; 3]; 2];
    w.tick(Some(near));
    w.goals(&mut goals);
    assert_eq!(goals, [w.path().points[18], w.path().points[19]]);
}
