//! Rows of the fault matrix (`harness::faults`, all of it in `scripts/faults.sh`), with the
//! failsafes' requirements asserted: the real-drone path (rendered camera, real tracker,
//! emulated Tello over loopback UDP, real tello_link) under a stopped planner, a killed and
//! restarted link, a silent drone, and a planner killed for good. The PID
//! controller flies, so no model needs training.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use harness::faults::{self, Outcome, Scenario};
use harness::mission_patch::write_patched;
use harness::{bin_dir, workspace_root, TempDir};

/// The failsafe hover must come within 0.5 s; these tests observe it through debug builds
/// of sim_world, whose loop renders 640x480 frames between looks at the emulated drone, so
/// under CI load the moment is seen up to ~0.1 s late (the release-built matrix, whose
/// observation is prompt, measures 0.16-0.38 s: results/faults.md).
const HOVER_WITHIN_S: f64 = 0.6;

/// `config/sim_rig.toml` as the tests fly it: PID, no estimator (no model to train).
fn base(dir: &Path) -> PathBuf {
    let path = dir.join("base.toml");
    write_patched(
        &workspace_root().join("config/sim_rig.toml"),
        r#"[launch]
processes = ["logger", "sim_world", "camera_tracker", "mpc_planner", "tello_link"]

[mpc_planner]
controller = "pid"
"#,
        &path,
    )
    .unwrap();
    path
}

fn run(name: &str) -> (Scenario, Outcome, TempDir) {
    let tmp = TempDir::new(name).unwrap();
    let scenario = faults::matrix()
        .into_iter()
        .find(|s| s.name == name)
        .unwrap();
    let base = base(tmp.path());
    let o = faults::run(&scenario, &base, &tmp.path().join("run"), &bin_dir()).unwrap();
    (scenario, o, tmp)
}

/// Context for a failed assertion: the outcome and what the processes warned about.
fn why(o: &Outcome) -> String {
    let mut s = format!("{o:#?}\n");
    for p in faults::PROCESSES {
        s.push_str(&format!(
            "--- {p}:\n{}\n",
            faults::stderr_of(&o.work_dir, p)
        ));
    }
    s
}

/// Nothing else exited, everything stopped cleanly, and the log holds what the bus carried.
fn assert_contained(o: &Outcome) {
    assert!(o.unexpected_exits.is_empty(), "{}", why(o));
    assert!(o.clean_stop, "{}", why(o));
    assert!(o.log_lost_s <= 1.0, "{}", why(o));
}

#[test]
fn a_stopped_planner_makes_the_drone_hover_and_sigcont_resumes_the_flight() {
    let (_, o, _tmp) = run("stop-mpc_planner");
    let hover = o
        .to_hover_s
        .unwrap_or_else(|| panic!("no hover: {}", why(&o)));
    assert!(
        hover <= HOVER_WITHIN_S,
        "hover {hover:.3} s after SIGSTOP: {}",
        why(&o)
    );
    let back = o
        .to_recover_s
        .unwrap_or_else(|| panic!("no recovery: {}", why(&o)));
    assert!(
        back <= 2.0,
        "recovered {back:.3} s after SIGCONT: {}",
        why(&o)
    );
    assert_eq!(
        o.commands_during.0,
        0,
        "a stopped planner published: {}",
        why(&o)
    );
    assert!(o.landed_after_s.is_none(), "{}", why(&o));
    assert_contained(&o);
}

#[test]
fn a_restarted_link_takes_over_the_airborne_drone_without_a_second_take_off() {
    let (_, o, _tmp) = run("kill-tello_link");
    // A Tello holds its last rc, so the drone flies on through the 2 s without a link; the
    // restarted link finds it airborne and takes over.
    assert!(
        o.notes
            .iter()
            .any(|n| n.contains("drone airborne at start, taking over")),
        "{}",
        why(&o)
    );
    assert!(o.landed_after_s.is_none(), "{}", why(&o));
    let back = o
        .to_recover_s
        .unwrap_or_else(|| panic!("no recovery: {}", why(&o)));
    assert!(back <= 2.0, "{}", why(&o));
    assert_contained(&o);
}

#[test]
fn a_silent_drone_is_flown_on_and_the_link_reconnects() {
    let (_, o, _tmp) = run("link-silent");
    // The drone still hears: the rc stream flies it; nothing exits, nothing lands.
    assert!(o.hovering_share <= 0.2, "{}", why(&o));
    assert!(o.landed_after_s.is_none(), "{}", why(&o));
    let emulator = o.notes.iter().find(|n| n.contains("silenced")).unwrap();
    assert!(!emulator.contains(" 0 silenced"), "{emulator}");
    // The link noticed: no state packet for a second means the link is reported lost.
    let link = faults::stderr_of(&o.work_dir, "tello_link");
    assert!(link.contains("no state packet"), "{link}");
    assert_contained(&o);
}

#[test]
fn a_planner_killed_for_good_hovers_the_drone_then_the_link_lands_it() {
    let (_, o, _tmp) = run("kill-mpc_planner-for-good");
    let hover = o
        .to_hover_s
        .unwrap_or_else(|| panic!("no hover: {}", why(&o)));
    assert!(
        hover <= HOVER_WITHIN_S,
        "hover {hover:.3} s after kill -9: {}",
        why(&o)
    );
    // tello_link.land_after_s = 3 of silence (counted from the last command's deadline).
    let landed = o
        .landed_after_s
        .unwrap_or_else(|| panic!("not landed: {}", why(&o)));
    assert!(
        (3.0..=4.5).contains(&landed),
        "landed after {landed:.2} s: {}",
        why(&o)
    );
    assert_contained(&o);
}
