//! The soak run in CI's size (`scripts/soak.sh --minutes 30` is the full one): 60 s of real-
//! time flight and 60 s of lockstep flights, a CPU hog pinned on one core throughout, the
//! PID controller (no model to train). Memory stays flat, lockstep flights reproduce each
//! other, nothing is left in shared memory, every process exits cleanly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use harness::soak::{self, PhaseReport, SoakPlan};
use harness::{bin_dir, workspace_root, TempDir};

fn assert_flat(r: &PhaseReport) {
    assert!(!r.memory.is_empty(), "{r:?}");
    for m in &r.memory {
        // A leak of one allocation per tick or frame would grow by megabytes over a minute;
        // allocator noise is well under 2 MiB.
        let grown = m.end_kib.saturating_sub(m.start_kib);
        assert!(grown <= 2048, "{} grew {grown} KiB: {r:?}", m.process);
    }
}

#[test]
fn two_minutes_under_a_cpu_hog_keep_memory_flat_and_lockstep_flights_identical() {
    let tmp = TempDir::new("soak").unwrap();
    let plan = SoakPlan {
        mission: workspace_root().join("config/default.toml"),
        patch: "[launch]\nprocesses = [\"logger\", \"mpc_planner\", \"sim_world\"]\n\n\
                [mpc_planner]\ncontroller = \"pid\"\n"
            .into(),
        realtime_s: 60.0,
        lockstep_s: 60.0,
        lockstep_flight_s: 30.0,
        hog: true,
        work_dir: tmp.path().to_path_buf(),
        bin: bin_dir(),
    };
    let reports = soak::run(&plan).unwrap();
    let table = soak::table(&reports);
    println!("{table}");
    let [rt, ls] = reports.as_slice() else {
        panic!("{table}")
    };
    assert!(rt.clean && ls.clean, "{table}");
    assert_flat(rt);
    assert_flat(ls);
    // A minute of 4 Hz flight: the log holds it (tens of KiB per second, not nothing).
    assert!(rt.log_bytes > 100_000, "{table}");
    assert!(ls.flights >= 2, "{table}");
    assert_eq!(ls.identical, Some(true), "{table}");
    assert_eq!(ls.missed_deadlines, 0, "{table}");
    assert_eq!(rt.leftovers + ls.leftovers, 0, "{table}");
}
