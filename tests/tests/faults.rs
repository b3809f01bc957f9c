//! Rows of the fault matrix (`harness::faults`, all of it in `scripts/faults.sh`), with the
//! failsafes' requirements asserted: the real-drone path (rendered camera, real tracker,
//! emulated Tello over loopback UDP, real tello_link) under a stopped planner, a killed and
//! restarted link, a frozen camera, a silent drone, and a planner killed for good; and
//! launch.sh's restart of a killed link. The PID controller flies, so no model needs
//! training.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use harness::faults::{self, Outcome, Scenario};
use harness::mission_patch::write_patched;
use harness::{bin_dir, workspace_root, TempDir};

/// The failsafe hover must come within 0.5 s (the release-built matrix measures 0.15-0.30 s:
/// results/faults.md). Debug builds see it as promptly since the renderer's noise source is
/// optimised in them too (Cargo.toml); before, sim_world's debug loop spent 24 ms of each
/// 33 ms frame rendering and saw the hover up to 0.3 s late.
const HOVER_WITHIN_S: f64 = 0.5;

/// `config/sim_rig.toml` as the tests fly it: PID, no estimator (no model to train).
fn base(dir: &Path) -> PathBuf {
    let path = dir.join("base.toml");
    write_patched(
        &workspace_root().join("config/sim_rig.toml"),
        r#"[launch]
processes = ["logger", "watchdog", "sim_world", "camera_tracker", "mpc_planner", "tello_link"]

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

/// The drone hovered within [`HOVER_WITHIN_S`] of the fault (`after`: which, for the message).
fn assert_hovered(o: &Outcome, after: &str) {
    let hover = o
        .to_hover_s
        .unwrap_or_else(|| panic!("no hover {after}: {}", why(o)));
    assert!(
        hover <= HOVER_WITHIN_S,
        "hover {hover:.3} s {after}: {}",
        why(o)
    );
}

/// The drone flew on commands again within 2 s of the fault's end.
fn assert_recovered(o: &Outcome) {
    let back = o
        .to_recover_s
        .unwrap_or_else(|| panic!("no recovery: {}", why(o)));
    assert!(
        back <= 2.0,
        "recovered {back:.3} s after the fault: {}",
        why(o)
    );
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
    assert_hovered(&o, "after SIGSTOP");
    assert_recovered(&o);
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
    assert_recovered(&o);
    assert_contained(&o);
}

#[test]
fn a_stopped_link_is_killed_by_the_watchdog_and_restarted_to_hover_the_drone() {
    let (_, o, _tmp) = run("stop-tello_link");
    assert!(
        o.notes
            .iter()
            .any(|n| n.contains("watchdog: tello_link (pid")),
        "{}",
        why(&o)
    );
    assert!(
        o.notes
            .iter()
            .any(|n| n.contains("drone airborne at start, taking over")),
        "{}",
        why(&o)
    );
    let hover = o
        .to_hover_s
        .unwrap_or_else(|| panic!("no hover: {}", why(&o)));
    assert!(
        hover <= 1.0,
        "hover {hover:.3} s after SIGSTOP: {}",
        why(&o)
    );
    assert!(o.landed_after_s.is_none(), "{}", why(&o));
    assert_contained(&o);
}

#[test]
fn a_frozen_camera_is_caught_by_the_tracker_and_the_drone_hovers_until_it_thaws() {
    let (_, o, _tmp) = run("camera-frozen");
    assert_hovered(&o, "into the freeze");
    // Most of the freeze hovering (a tracker fooled by the repeats would score near 0).
    assert!(o.hovering_share >= 0.5, "{}", why(&o));
    assert_recovered(&o);
    // Nothing was planned from a stale picture.
    assert!(o.commands_during.0 <= 2, "{}", why(&o));
    let tracker = o
        .notes
        .iter()
        .find(|n| n.contains("repeated frames"))
        .unwrap();
    assert!(!tracker.contains(" 0 repeated frames"), "{tracker}");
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
    assert_hovered(&o, "after kill -9");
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

/// The pid of the `name` process running on bus prefix `prefix` (launch.sh gives it
/// `--prefix <prefix><run id>_`).
fn pid_of(name: &str, prefix: &str) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
        let args: Vec<&[u8]> = cmdline.split(|b| *b == 0).collect();
        let is_it = args.first()?.ends_with(name.as_bytes())
            && args.iter().any(|a| a.starts_with(prefix.as_bytes()));
        is_it.then_some(pid)
    })
}

/// What a flight under launch.sh showed after a fault of the link.
struct UnderLaunch {
    /// Seconds from the fault to the drone hovering (sticks centred).
    hover_s: f64,
    /// Seconds from the fault to the drone flying commands again.
    flying_s: f64,
    stdout: String,
    stderr: String,
    context: String,
}

/// Flies the real-drone path under launch.sh (the watchdog in the process set), does
/// `fault` to the link's pid 6 s into the flight, waits for `then` on stdout, flies 2 s
/// more and stops it with SIGINT; measures from the log.
fn fault_the_link_under_launch(tag: &str, fault: impl FnOnce(i32), then: &str) -> UnderLaunch {
    let tmp = TempDir::new(tag).unwrap();
    let domain = harness::DomainGuard::new(tag);
    let scenario = faults::matrix()
        .into_iter()
        .find(|s| s.name == "kill-tello_link-for-good")
        .unwrap();
    let run_dir = tmp.path().join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let (mission, _) =
        faults::write_mission(&base(tmp.path()), &scenario, domain.prefix(), &run_dir).unwrap();
    let (out, err) = (run_dir.join("launch.out"), run_dir.join("launch.err"));
    let mut launch = harness::ChildGuard::spawn_group(
        "launch.sh",
        Command::new(workspace_root().join("scripts/launch.sh"))
            .arg("--config")
            .arg(&mission)
            .arg("--no-build")
            .env("LF_BIN_DIR", bin_dir())
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(std::fs::File::create(&err).unwrap()),
    )
    .unwrap();
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let context = || format!("--- stdout:\n{}\n--- stderr:\n{}", read(&out), read(&err));
    let wait_for = |what: &str, timeout_s: u64| {
        let start = Instant::now();
        while !read(&out).contains(what) {
            assert!(
                start.elapsed().as_secs() < timeout_s,
                "no `{what}` within {timeout_s} s:\n{}",
                context()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    // Airborne and flown by the planner for a few seconds.
    wait_for("tello emulator listening", 30);
    std::thread::sleep(Duration::from_secs(6));
    let link = pid_of("tello_link", domain.prefix()).expect("no tello_link running");
    let fault_ns = runtime::monotonic_ns();
    fault(link);
    wait_for(then, 10);
    std::thread::sleep(Duration::from_secs(2));
    launch.signal(libc::SIGINT);
    launch
        .wait_timeout(Duration::from_secs(15))
        .expect("launch.sh did not stop");
    // From the log: the drone hovered soon after the fault (sticks centred by the new link),
    // then flies the planner's commands again (sticks off centre).
    let log = read(&out)
        .lines()
        .find_map(|l| l.strip_prefix("log: "))
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("no log: line\n{}", context()));
    let (mut hover_ns, mut flying_ns) = (None, None);
    flight_log::read_log(&log, |m| {
        if m.topic != "latent_flight/sim_ground_truth" || flying_ns.is_some() {
            return;
        }
        let v: serde_json::Value = serde_json::from_slice(m.data).unwrap();
        let stamp = v["header"]["stamp_ns"].as_u64().unwrap();
        match (hover_ns, v["hovering"] == 1) {
            (None, true) if stamp > fault_ns => hover_ns = Some(stamp),
            (Some(_), false) => flying_ns = Some(stamp),
            _ => {}
        }
    })
    .unwrap();
    let secs = |ns: Option<u64>, what: &str| {
        let ns = ns.unwrap_or_else(|| panic!("no {what} after the fault\n{}", context()));
        (ns - fault_ns) as f64 * 1e-9
    };
    let r = UnderLaunch {
        hover_s: secs(hover_ns, "hover"),
        flying_s: secs(flying_ns, "flight"),
        stdout: read(&out),
        stderr: read(&err),
        context: context(),
    };
    assert!(harness::wait_for_no_leftovers(domain.prefix(), Duration::from_secs(3)).is_empty());
    r
}

impl UnderLaunch {
    /// launch.sh restarted the killed link with `--take-over`, and it took the drone over
    /// once (a link that takes off does not print this).
    fn assert_restarted_once(&self) {
        assert!(
            self.stderr
                .contains("tello_link died (signal: 9 (SIGKILL)); restarting it with --take-over"),
            "{}",
            self.context
        );
        assert_eq!(
            self.stdout.matches("drone airborne at start").count(),
            1,
            "{}",
            self.context
        );
    }

    /// Prints the figures of `fault` and asserts the drone hovered within `hover_s` of it
    /// and flew the plan again within `flying_s`.
    fn assert_within(&self, fault: &str, hover_s: f64, flying_s: f64) {
        println!(
            "{fault} under launch.sh: hover {:.3} s later, flying the plan {:.3} s later",
            self.hover_s, self.flying_s
        );
        let context = &self.context;
        assert!(
            self.hover_s <= hover_s,
            "hover {:.3} s after {fault}\n{context}",
            self.hover_s
        );
        assert!(
            self.flying_s <= flying_s,
            "flying {:.3} s after {fault}\n{context}",
            self.flying_s
        );
    }
}

#[test]
fn launch_restarts_a_killed_link_at_once_and_it_hovers_the_drone_without_a_take_off() {
    let r = fault_the_link_under_launch(
        "launch_link",
        // SAFETY: kill(2) on the pid just read from /proc, a process of this test's run.
        |pid| unsafe {
            libc::kill(pid, libc::SIGKILL);
        },
        "drone airborne at start, taking over",
    );
    let context = &r.context;
    r.assert_restarted_once();
    assert!(
        r.stdout.contains("sim_world link: the drone landed"),
        "{context}"
    );
    r.assert_within("kill -9 tello_link", 0.5, 2.0);
}

#[test]
fn the_watchdog_kills_a_stopped_link_and_its_restart_hovers_the_drone() {
    let r = fault_the_link_under_launch(
        "launch_stop_link",
        // SAFETY: kill(2) on the pid just read from /proc, a process of this test's run.
        |pid| unsafe {
            libc::kill(pid, libc::SIGSTOP);
        },
        "drone airborne at start, taking over",
    );
    let context = &r.context;
    assert!(
        r.stdout.contains("watchdog: tello_link (pid"),
        "the watchdog did not kill the stopped link\n{context}"
    );
    r.assert_restarted_once();
    // The chaos issue's targets: hovering ≤ 1.0 s after the freeze, flying ≤ 2 s after.
    r.assert_within("SIGSTOP tello_link (the watchdog on)", 1.0, 2.0);
}
