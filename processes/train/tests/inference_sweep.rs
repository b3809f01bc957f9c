//! The real `inference_sweep` on a 2-D latent model that the real `train` fitted to a task
//! family the real `sim_world collect` drew.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use harness::TempDir;

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Three payloads of the family, two short episodes each.
fn family(dir: &Path) -> Vec<PathBuf> {
    let mission = harness::write_mission(
        dir,
        &harness::unique_prefix("family"),
        "[sim_world]\nduration_s = 1.0\n",
    )
    .unwrap();
    run(Command::new(harness::bin("sim_world"))
        .arg("--config")
        .arg(&mission)
        .args(["collect", "--tasks", "family", "--family-tasks", "3"])
        .args(["--episodes", "2", "--ticks", "40", "--quiet", "--out-dir"])
        .arg(dir.join("data")));
    let mut sets: Vec<PathBuf> = std::fs::read_dir(dir.join("data"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    sets.sort();
    assert_eq!(sets.len(), 3, "{sets:?}");
    sets
}

#[test]
fn a_2d_latent_gets_a_convergence_row_per_dimension_beside_the_joint_one() {
    let dir = TempDir::new("inference_sweep").unwrap();
    let sets = family(dir.path());
    let model = dir.path().join("m.safetensors");
    let mut train = Command::new(env!("CARGO_BIN_EXE_train"));
    for s in &sets {
        train.arg("--data").arg(s);
    }
    run(train.arg("--out").arg(&model).args([
        "--latent-dims",
        "2",
        "--members",
        "2",
        "--hidden",
        "16,16",
        "--epochs",
        "2",
        "--batch",
        "32",
        "--quiet",
    ]));
    let report = dir.path().join("r.md");
    let stdout = run(Command::new(env!("CARGO_BIN_EXE_inference_sweep"))
        .arg("--model")
        .arg(&model)
        .arg("--data")
        .arg(&sets[0])
        .args([
            "--grid-only",
            "--grid-points",
            "7",
            "--episodes",
            "1",
            "--ticks",
            "12",
            "--out",
        ])
        .arg(&report));
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(md.contains("| grid |"), "{md}");
    let section = md
        .split("## The exact posterior per latent dimension")
        .nth(1)
        .expect("no per-dimension section");
    for d in ["| z[0] |", "| z[1] |"] {
        assert!(section.contains(d), "{d}: {section}");
    }
    // Each row: first within, within for good, within at the end (n/1), last error.
    let row = section.lines().find(|l| l.starts_with("| z[0] |")).unwrap();
    let cells: Vec<&str> = row
        .split('|')
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .collect();
    assert_eq!(cells.len(), 5, "{row}");
    assert!(cells[3].ends_with("/1"), "{row}");
    assert!(cells[4].parse::<f32>().unwrap() >= 0.0, "{row}");
    assert!(
        stdout
            .lines()
            .last()
            .unwrap()
            .starts_with("BENCH inference_sweep "),
        "{stdout}"
    );
}
