//! Table 1's guarantees: two controllers of a cell meet the same world (paired seeds,
//! through the real processes), and the committed reports are what their runs files give.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use harness::flight::fly_lockstep;
use harness::{bin_dir, workspace_root, TempDir};

/// Every tick's (wind, onboard drift) and the drone's positions of a 6 s PID flight of the
/// default mission, flight seed 3, with `gains`.
fn world_of(gains: &str, dir: &Path) -> (Vec<serde_json::Value>, Vec<serde_json::Value>) {
    let patch = format!(
        "[launch]\nprocesses = [\"logger\", \"mpc_planner\", \"sim_world\"]\nseed = 3\n\n\
         [mpc_planner]\ncontroller = \"pid\"\n\n{gains}"
    );
    let mission = workspace_root().join("config/default.toml");
    let flown = fly_lockstep(&mission, &patch, 6.0, dir, &bin_dir()).unwrap();
    let (mut disturbances, mut positions) = (Vec::new(), Vec::new());
    flight_log::read_log(&flown.log, |m| {
        if m.topic == "latent_flight/sim_ground_truth" {
            let g: serde_json::Value = serde_json::from_slice(m.data).unwrap();
            disturbances.push(serde_json::json!([g["wind_mps"], g["velocity_bias_mps"]]));
            positions.push(g["drone_pos_m"].clone());
        }
    })
    .unwrap();
    assert!(
        disturbances.len() > 20,
        "{} ground truths",
        disturbances.len()
    );
    (disturbances, positions)
}

#[test]
fn two_controllers_on_one_flight_seed_meet_the_same_disturbances() {
    let dir = TempDir::new("table1_paired").unwrap();
    let soft = "[mpc_planner.pid]\nkp = [2.0, 2.0, 400.0]\n";
    let stiff = "[mpc_planner.pid]\nkp = [8.0, 8.0, 400.0]\nkd = [15.0, 15.0, 0.0]\n";
    let (a, pa) = world_of(soft, &dir.path().join("soft"));
    let (b, pb) = world_of(stiff, &dir.path().join("stiff"));
    assert_ne!(pa, pb, "the two controllers flew differently");
    assert!(
        a.iter().any(|d| d[0][0].as_f64() != Some(0.0)),
        "the realistic rig has wind"
    );
    let n = a.len().min(b.len());
    assert_eq!(
        a[..n],
        b[..n],
        "the same flight seed, the same disturbances"
    );
}

#[test]
fn the_committed_reports_are_what_their_runs_files_give() {
    let root = workspace_root();
    let mut checked = 0;
    for name in ["table1", "table1-quick"] {
        let runs = root.join(format!("results/{name}/runs.jsonl"));
        if !runs.exists() {
            continue;
        }
        let runs = harness::table1::read_runs(&runs).unwrap();
        let md = std::fs::read_to_string(root.join(format!("results/{name}.md"))).unwrap();
        assert_eq!(
            harness::table1_report::markdown(&runs),
            md,
            "results/{name}.md is not what scripts/table1.sh --report writes"
        );
        checked += 1;
    }
    assert!(checked > 0, "no results/table1*/runs.jsonl");
}
