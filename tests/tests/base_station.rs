//! The rig's path split across two hosts on one machine: the drone side
//! (config/drone_side.toml: the simulated camera and Tello, the tracker, the link) and the
//! base station (config/base_station.toml: the planner) in network namespaces of their own,
//! joined by a veth pair and the tunnel, the base station's monotonic clock 7 s ahead. The
//! flight completes; the hop's latency is measured (printed); a 2 s cut of the veth makes the drone
//! hover once the last command's deadline passes and it flies again within 2 s of the
//! link's return; with 50 ms added each way, no command deadline is missed.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use harness::split_run::{
    fly, latencies, missed_by, quantile, read, NetEvent, SplitPlan, SplitRun,
};
use harness::{bin_dir, unique_prefix, wait_for_no_leftovers, TempDir};

/// The PID planner (no model to train) on the base station, no estimator.
const BASE: &str = "[launch]\nprocesses = [\"logger\", \"tunnel\", \"mpc_planner\"]\n\n\
                    [mpc_planner]\ncontroller = \"pid\"\n";
const CLOCK_OFFSET_S: u32 = 7;
const CUT_AT_S: f64 = 16.0;
const DELAY_AT_S: f64 = 24.0;
const DURATION_S: f64 = 36.0;

fn plan(dir: &TempDir) -> SplitPlan {
    SplitPlan {
        bin_dir: bin_dir(),
        dir: dir.path().to_path_buf(),
        duration_s: DURATION_S,
        clock_offset_s: CLOCK_OFFSET_S,
        drone_patch: String::new(),
        base_patch: BASE.into(),
        events: vec![
            (CUT_AT_S, NetEvent::Cut(true)),
            (CUT_AT_S + 2.0, NetEvent::Cut(false)),
            (DELAY_AT_S, NetEvent::Delay(Duration::from_millis(50))),
        ],
        prefixes: (unique_prefix("split_drone"), unique_prefix("split_base")),
        probe_period_s: None,
    }
}

/// CLOCK_MONOTONIC and CLOCK_REALTIME of event `i`.
fn at(run: &SplitRun, i: usize) -> (u64, u64) {
    (run.events[i].0, run.events[i].1)
}

#[test]
fn a_flight_split_across_two_hosts_holds_its_period_through_a_cut_and_a_slow_network() {
    let dir = TempDir::new("split").unwrap();
    let plan = plan(&dir);
    let run = fly(&plan).unwrap_or_else(|e| panic!("{e} (outputs in {})", dir.path().display()));
    let drone = read(&run.drone_log).unwrap();
    let base = read(&run.base_log).unwrap();
    let ((cut_mono, cut_wall), (back_mono, back_wall), (delay_mono, delay_wall)) =
        (at(&run, 0), at(&run, 1), at(&run, 2));
    let wall_minus_mono = cut_wall as i128 - cut_mono as i128;
    let mono = |wall: u64| (wall as i128 - wall_minus_mono) as u64;

    // The base station ran on the drone side's clock: its tunnel measured the 7 s.
    let offset = base
        .offsets
        .last()
        .expect("no clock offset in the base station's log");
    let off_by = offset.offset_ns + i64::from(CLOCK_OFFSET_S) * 1_000_000_000;
    assert!(off_by.abs() < 5_000_000, "offset {offset:?}");

    // Before the cut: every command in time, and what the hop adds.
    let ticks = latencies(&drone, &base);
    let before: Vec<_> = ticks.iter().filter(|t| t.arrived_ns < cut_wall).collect();
    assert!(before.len() > 20, "{} ticks before the cut", before.len());
    let hop: Vec<f64> = before.iter().map(|t| t.hop_ms()).collect();
    let total: Vec<f64> = before.iter().map(|t| t.total_ms).collect();
    let local: Vec<f64> = before.iter().map(|t| t.total_ms - t.hop_ms()).collect();
    let q = |v: &[f64]| (quantile(v, 0.5), quantile(v, 0.99));
    eprintln!(
        "obs → command: with the hop p50/p99 {:.1}/{:.1} ms, without it {:.1}/{:.1} ms; the hop {:.2}/{:.2} ms",
        q(&total).0, q(&total).1, q(&local).0, q(&local).1, q(&hop).0, q(&hop).1
    );
    // Measured, not bounded here (a timed assertion fails on a loaded machine, not on a
    // slow tunnel): the release figures are scripts/base_station.sh's. What must hold is
    // that every command made its deadline.
    assert_eq!(
        missed_by(&drone, cut_mono),
        0,
        "deadlines missed before the cut"
    );

    // The cut: from 0.5 s after the last command's deadline until the link is back, the
    // drone hovers.
    let last = drone
        .commands
        .iter()
        .rfind(|c| mono(c.log_time_ns) < back_mono)
        .expect("no command before the link came back");
    let from = last.msg.deadline_ns + 500_000_000;
    let cut_truth: Vec<_> = drone
        .truth
        .iter()
        .filter(|g| (from..back_mono).contains(&g.header.stamp_ns))
        .collect();
    assert!(
        cut_truth.len() >= 3,
        "{} samples in the cut",
        cut_truth.len()
    );
    assert!(
        cut_truth.iter().all(|g| g.hovering == 1),
        "flew on without commands"
    );
    // ...and flies again within 2 s of its return.
    let again = drone
        .commands
        .iter()
        .find(|c| c.log_time_ns > back_wall)
        .expect("no command after the link came back");
    let recovered_s = (mono(again.log_time_ns) - back_mono) as f64 * 1e-9;
    eprintln!(
        "cut: last deadline {:.2} s before the return; commands again {recovered_s:.2} s after it",
        (back_mono.saturating_sub(last.msg.deadline_ns)) as f64 * 1e-9
    );
    assert!(
        recovered_s <= 2.0,
        "recovered {recovered_s:.2} s after the link came back"
    );

    // 50 ms each way: the period holds (no deadline missed), and the delay was there.
    let end = cut_mono + ((DURATION_S - 2.0 - CUT_AT_S) * 1e9) as u64;
    let (from, to) = (delay_mono + 1_000_000_000, end);
    assert_eq!(
        missed_by(&drone, to) - missed_by(&drone, from),
        0,
        "deadlines missed with 50 ms each way"
    );
    let slow: Vec<f64> = ticks
        .iter()
        .filter(|t| t.arrived_ns > delay_wall + 1_000_000_000)
        .map(|t| t.hop_ms())
        .collect();
    assert!(slow.len() > 10, "{} ticks with the delay", slow.len());
    assert!(
        quantile(&slow, 0.5) >= 100.0,
        "hop p50 {:.1} ms with 50 ms each way",
        quantile(&slow, 0.5)
    );

    for prefix in [&plan.prefixes.0, &plan.prefixes.1] {
        let left = wait_for_no_leftovers(prefix, Duration::from_secs(2));
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}
