//! The real `preflight` binary against the rig on its stand (`sim_world stand`: the emulated
//! Tello over loopback UDP, the rendered camera on the frame service): it passes, and each
//! failure gives its own message: no drone, low battery, no camera, the payload not in
//! view, a model that does not match the mission.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use harness::faults::write_rig_mission;
use harness::mission_patch::write_patched;
use harness::{bin, workspace_root, ChildGuard, DomainGuard, TempDir};

/// `config/sim_rig.toml` with the PID planner (no model needed) and no estimator.
const PID: &str = r#"
[launch]
processes = ["logger", "watchdog", "sim_world", "camera_tracker", "mpc_planner", "tello_link"]

[mpc_planner]
controller = "pid"

[tello_link]
handshake_attempts = 2
reply_timeout_s = 0.3

[preflight]
# The emulator's state stream on a loaded 2-core machine (9 Hz when idle): this test is about
# the items' verdicts, the threshold's is unit-tested.
min_state_hz = 4.0
"#;

/// The PID rig on `domain`'s prefix and loopback ports of its own, in `dir/good/`.
fn good_mission(dir: &Path, domain: &DomainGuard) -> PathBuf {
    let d = dir.join("good");
    std::fs::create_dir_all(&d).unwrap();
    let base = d.join("base.toml");
    write_patched(&workspace_root().join("config/sim_rig.toml"), PID, &base).unwrap();
    write_rig_mission(&base, "", domain.prefix(), &d).unwrap().0
}

/// A case: `good` with `patch` over it (the same prefix and ports), in `dir/<name>/`.
fn mission(good: &Path, dir: &Path, name: &str, patch: &str) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let path = d.join("mission.toml");
    write_patched(good, patch, &path).unwrap();
    path
}

/// `sim_world stand` on `mission`, once its emulator listens (its stdout kept open).
struct Stand {
    child: ChildGuard,
    _stdout: std::io::Lines<std::io::BufReader<std::process::ChildStdout>>,
}

impl Stand {
    fn start(mission: &Path, domain: &DomainGuard) -> Self {
        let mut child = ChildGuard::spawn(
            "sim_world",
            Command::new(bin("sim_world"))
                .arg("--config")
                .arg(mission)
                .args(["--prefix", domain.prefix(), "stand"]),
        )
        .unwrap();
        let mut lines = child.stdout_lines().unwrap();
        harness::wait_for_line(&mut lines, Duration::from_secs(20), |l| {
            l.contains("tello emulator listening")
        })
        .expect("sim_world stand did not start");
        Self {
            child,
            _stdout: lines,
        }
    }

    /// Stops it in order (SIGINT), so it leaves nothing behind.
    fn stop(mut self) {
        self.child.signal(libc::SIGINT);
        assert!(self.child.wait_timeout(Duration::from_secs(10)).is_some());
    }
}

fn preflight(mission: &Path, domain: &DomainGuard) -> (bool, String) {
    let out: Output = Command::new(bin("preflight"))
        .arg("--config")
        .arg(mission)
        .args(["--prefix", domain.prefix()])
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

/// A model trained without a latent (`--latent none`): not one the estimator can use.
fn model_without_latent(dir: &Path) -> PathBuf {
    let [a, b] = harness::collect_datasets(dir, 2, 60).unwrap();
    let model = dir.join("none.safetensors");
    let out = Command::new(bin("train"))
        .arg("--data")
        .arg(a)
        .arg("--data")
        .arg(b)
        .arg("--out")
        .arg(&model)
        .args([
            "--latent",
            "none",
            "--members",
            "1",
            "--hidden",
            "8",
            "--epochs",
            "1",
        ])
        .args(["--batch", "32", "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    model
}

/// A patch flying the latent planner and the estimator on the model at `path`.
fn with_model(path: &str) -> String {
    format!(
        "[launch]\nprocesses = [\"logger\", \"sim_world\", \"camera_tracker\", \
         \"latent_estimator\", \"mpc_planner\", \"tello_link\"]\n\n\
         [model]\npath = {path:?}\nmissing = \"require\"\n\n\
         [mpc_planner]\ncontroller = \"history\"\n"
    )
}

/// The line of `item` in the checklist.
fn line<'a>(text: &'a str, item: &str) -> &'a str {
    text.lines()
        .find(|l| l.contains(item))
        .unwrap_or_else(|| panic!("no `{item}` in\n{text}"))
}

#[test]
fn the_rig_on_its_stand_passes_and_each_fault_fails_its_own_item() {
    let tmp = TempDir::new("preflight").unwrap();
    let domain = DomainGuard::new("preflight");
    let no_latent = model_without_latent(tmp.path());
    let good = good_mission(tmp.path(), &domain);
    let sim = Stand::start(&good, &domain);

    let (ok, text) = preflight(&good, &domain);
    assert!(ok, "{text}");
    assert_eq!(text.matches("[PASS]").count(), 8, "{text}");
    assert!(
        line(&text, "model loads").contains("without a model"),
        "{text}"
    );
    assert!(text.contains("preflight: ready to fly"), "{text}");

    // Each fault fails its own item, with its own words; the others still pass.
    let cases = [
        (
            "nocamera",
            "[camera_tracker]\nsource = { kind = \"mjpeg\", path = \"nowhere.mjpeg\", fps = 30 }\n",
            "camera delivers frames",
            "nowhere.mjpeg",
        ),
        (
            "notinview",
            "[camera_tracker.tracker.hsv]\nhue_min_deg = 200.0\nhue_max_deg = 220.0\n",
            "payload tracked",
            "the payload is not in view",
        ),
        (
            "nomodel",
            &with_model("missing.safetensors"),
            "model loads and matches",
            "missing.safetensors",
        ),
        (
            "mismatch",
            &with_model(&no_latent.display().to_string()),
            "model loads and matches",
            "no latent input",
        ),
    ];
    for (name, patch, item, words) in cases {
        let (ok, text) = preflight(&mission(&good, tmp.path(), name, patch), &domain);
        assert!(!ok, "{name}: {text}");
        let l = line(&text, item);
        assert!(
            l.contains("[FAIL]") && l.contains(words),
            "{name}: {l}\n{text}"
        );
        assert_eq!(
            text.matches("[FAIL]").count(),
            1 + usize::from(name == "nocamera"),
            "{name}: {text}"
        );
        assert!(
            line(&text, "drone answers").contains("[PASS]"),
            "{name}: {text}"
        );
    }
    sim.stop();

    // A low battery: the emulated Tello started at 15 %.
    let low = mission(
        &good,
        tmp.path(),
        "low",
        "[sim_world.link]\nbattery_pct = 15.0\n",
    );
    let sim = Stand::start(&low, &domain);
    let (ok, text) = preflight(&low, &domain);
    assert!(!ok);
    let l = line(&text, "battery charged");
    assert!(
        l.contains("[FAIL]") && l.contains("15 % is below the mission's minimum of 20 %"),
        "{text}"
    );
    sim.stop();

    // No drone, no camera: nothing runs.
    let (ok, text) = preflight(&good, &domain);
    assert!(!ok);
    assert!(
        line(&text, "drone answers").contains("no answer from 127.0.0.1:"),
        "{text}"
    );
    assert!(
        line(&text, "camera delivers").contains("nothing publishes frames"),
        "{text}"
    );
    assert!(text.contains("NOT ready"), "{text}");
    // The stand closed the domain as it stopped; preflight's runs left nothing either.
    assert_eq!(harness::leftovers(domain.prefix()), Vec::<PathBuf>::new());
}
