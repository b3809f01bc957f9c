//! The real `mass_experiment` binary on small `sim_world collect-quad` datasets.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use harness::{bin, write_mission, TempDir};

#[test]
fn the_mass_experiment_reports_every_mass_and_batch_size_and_plots_them() {
    let tmp = TempDir::new("mass").unwrap();
    let mission =
        write_mission(tmp.path(), "lft_mass_", "[sim_world]\nduration_s = 1.0\n").unwrap();
    let out = Command::new(bin("sim_world"))
        .arg("--config")
        .arg(&mission)
        .args([
            "collect-quad",
            "--episodes",
            "8",
            "--steps",
            "60",
            "--quiet",
            "--out-dir",
        ])
        .arg(tmp.path().join("data"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mass_experiment"));
    for m in ["0g", "50g", "100g"] {
        cmd.arg("--data")
            .arg(tmp.path().join(format!("data/collect-quad-{m}-seed7.mcap")));
    }
    let out = cmd
        .args([
            "--epochs",
            "4",
            "--steps",
            "30",
            "--holdout-episodes",
            "2",
            "--out",
        ])
        .arg(tmp.path().join("results"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(tmp.path().join("results/mass.md")).unwrap();
    for row in [
        "| 0.00 kg | -1.0 |",
        "| 0.05 kg | +0.0 |",
        "| 0.10 kg | +1.0 |",
    ] {
        assert!(md.contains(row), "{row} in {md}");
    }
    for batch in [10, 30, 100, 300, 1000] {
        assert!(
            md.contains(&format!("\n| {batch} | ")),
            "batch {batch} in {md}"
        );
    }
    let png = std::fs::read(tmp.path().join("results/mass-latent.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Too few episodes to hold any out: a clear error.
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mass_experiment"));
    let out = cmd
        .arg("--data")
        .arg(tmp.path().join("data/collect-quad-0g-seed7.mcap"))
        .args(["--holdout-episodes", "8"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("need more than the 8 held out"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
