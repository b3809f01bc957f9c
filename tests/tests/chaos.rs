//! The chaos run in CI's size (`scripts/chaos.sh --seconds 1800` is the full one): two
//! minutes of the whole real-drone path under the seeded fault schedule, every invariant of
//! `harness::chaos_check` held. The latent controller flies a small model trained here (at
//! a smaller planner preset than the mission's: the test binaries are debug builds).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use harness::chaos::{self, ChaosPlan};
use harness::mission_patch::write_patched;
use harness::{bin_dir, chaos_check, workspace_root, TempDir};

#[test]
fn two_minutes_of_random_faults_break_no_invariant() {
    let tmp = TempDir::new("chaos").unwrap();
    let model = harness::small_model(tmp.path()).unwrap();
    let base = tmp.path().join("base.toml");
    write_patched(
        &workspace_root().join("config/sim_rig.toml"),
        &format!(
            "[model]\npath = \"{m}\"\n\n\
             [mpc_planner]\npopulation = 100\nelites = 10\niterations = 3\n",
            m = model.display()
        ),
        &base,
    )
    .unwrap();
    let plan = ChaosPlan {
        mission: base,
        seconds: 120.0,
        seed: 1,
        work_dir: tmp.path().join("run"),
        bin: bin_dir(),
    };
    let sorties = chaos::run(&plan).unwrap();
    let verdict = chaos_check::check(&sorties);
    let report = chaos_check::markdown(&verdict, "the CI chaos test");
    println!("{report}");
    // The schedule hits every kind of process several times in two minutes.
    assert!(verdict.faults.len() >= 15, "{report}");
    assert!(
        verdict.faults.iter().filter(|f| f.checked).count() >= 5,
        "{report}"
    );
    assert!(verdict.violations.is_empty(), "{report}");
}
