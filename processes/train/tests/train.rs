//! The real `train` binary on datasets written by the real `sim_world collect`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output};

use harness::TempDir;
use mbrl::model::model_file::{LatentKind, ModelFile};

const TRAIN: &str = env!("CARGO_BIN_EXE_train");

fn collect(dir: &Path) {
    harness::collect_datasets(dir, 4, 60).unwrap();
}

fn train(dir: &Path, out: &str, extra: &[&str]) -> Output {
    Command::new(TRAIN)
        .arg("--data")
        .arg(dir.join("data/collect-18cm-seed7.mcap"))
        .arg("--data")
        .arg(dir.join("data/collect-30cm-seed7.mcap"))
        .arg("--out")
        .arg(dir.join(out))
        .args([
            "--members",
            "2",
            "--hidden",
            "24,24",
            "--epochs",
            "4",
            "--batch",
            "64",
            "--quiet",
        ])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn train_writes_a_loadable_reproducible_model_with_its_latent_table() {
    let dir = TempDir::new("train").unwrap();
    collect(dir.path());
    let out = train(dir.path(), "a.safetensors", &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("hold-out NLL"), "{stdout}");
    assert!(stdout.contains("hold-out MSE area"), "{stdout}");
    let f = ModelFile::load(&dir.path().join("a.safetensors")).unwrap();
    assert_eq!(f.model.members(), 2);
    assert_eq!(f.model.input_dim(), 67, "o + 10 o + 10 a + a + z");
    assert_eq!(f.model.latents.len(), 2);
    assert_eq!(
        (f.model.latents[0].mean[0], f.model.latents[1].mean[0]),
        (-1.0, 1.0)
    );
    assert_eq!(f.meta.tasks, ["string 0.18 m", "string 0.3 m"]);
    assert_eq!(f.meta.latent_mode, LatentKind::Structured);
    for dim in ["u", "v", "area"] {
        let png = dir.path().join(format!("a-prediction-{dim}.png"));
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{}", png.display());
    }

    // The same seed writes the same bytes; another seed does not.
    assert!(train(dir.path(), "b.safetensors", &[]).status.success());
    let a = std::fs::read(dir.path().join("a.safetensors")).unwrap();
    assert_eq!(a, std::fs::read(dir.path().join("b.safetensors")).unwrap());
    assert!(train(dir.path(), "c.safetensors", &["--seed", "2"])
        .status
        .success());
    assert_ne!(a, std::fs::read(dir.path().join("c.safetensors")).unwrap());

    // The baselines: history without latent, and neither.
    let out = train(dir.path(), "h.safetensors", &["--latent", "none"]);
    assert!(out.status.success());
    let h = ModelFile::load(&dir.path().join("h.safetensors")).unwrap();
    assert_eq!((h.model.input_dim(), h.model.latent_dims), (66, 0));
    let out = train(
        dir.path(),
        "n.safetensors",
        &["--latent", "none", "--history", "0"],
    );
    assert!(out.status.success());
    assert_eq!(
        ModelFile::load(&dir.path().join("n.safetensors"))
            .unwrap()
            .model
            .input_dim(),
        6
    );
}

#[test]
fn a_file_that_is_not_a_dataset_is_named_in_the_error() {
    let dir = TempDir::new("train_bad").unwrap();
    let bogus = dir.path().join("bogus.mcap");
    std::fs::write(&bogus, "no").unwrap();
    let out = Command::new(TRAIN)
        .arg("--data")
        .arg(&bogus)
        .arg("--out")
        .arg(dir.path().join("m.safetensors"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bogus.mcap"), "{err}");
    assert!(!dir.path().join("m.safetensors").exists());
}
