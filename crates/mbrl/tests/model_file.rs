//! Model files: save → load is exact; bad files are errors naming what is wrong.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use mbrl::model::context_encoder::ContextEncoder;
use mbrl::model::ensemble_mlp::{Activation, Workspace};
use mbrl::model::gaussian::Gaussian;
use mbrl::model::history::HistoryLayout;
use mbrl::model::model_file::{LatentKind, ModelFile, ModelFileError, ModelMeta, FORMAT_VERSION};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn file() -> ModelFile {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let layout = HistoryLayout {
        obs_history: 2,
        action_history: 2,
    };
    let mut model = ProbabilisticEnsemble::new(
        3,
        layout.feature_dim() + 1,
        vec![16, 16],
        3,
        Activation::Silu,
        || rng.random(),
    )
    .with_latent(1);
    model.latents = vec![
        Gaussian {
            mean: vec![-1.0],
            log_sigma: vec![-2.0],
        },
        Gaussian {
            mean: vec![1.0],
            log_sigma: vec![-2.1],
        },
    ];
    model.elites = vec![2, 0];
    for (m, s) in model
        .input_norm
        .mean
        .iter_mut()
        .zip(model.input_norm.std.iter_mut())
    {
        *m = rng.random();
        *s = 0.5 + rng.random::<f32>();
    }
    ModelFile {
        model,
        history: layout,
        meta: ModelMeta {
            format_version: FORMAT_VERSION,
            members: 0,
            input_dim: 0,
            hidden: vec![],
            output_dim: 0,
            activation: Activation::Silu,
            obs_history: 0,
            action_history: 0,
            latent_dims: 0,
            latent_mode: LatentKind::Structured,
            tasks: vec!["string 18 cm".into(), "string 30 cm".into()],
            elites: vec![],
            training: serde_json::json!({"epochs": 3}),
            dataset_hash: "abc123".into(),
            encoder_hidden: None,
        },
    }
}

fn predict(m: &ProbabilisticEnsemble) -> Vec<f32> {
    let rows = 7;
    let input: Vec<f32> = (0..m.members() * rows * m.input_dim())
        .map(|i| (i % 13) as f32 / 6.0 - 1.0)
        .collect();
    let mut ws = Workspace::new(m.net.shape(), rows);
    let mut x = vec![0.0; input.len()];
    m.normalise(&input, &mut x);
    m.net.forward(&x, &mut ws);
    ws.output().to_vec()
}

#[test]
fn save_then_load_gives_bit_identical_predictions() {
    let dir = harness::TempDir::new("model_file").unwrap();
    let path = dir.path().join("model.safetensors");
    let f = file();
    f.save(&path).unwrap();
    let back = ModelFile::load(&path).unwrap();
    assert_eq!(back.model, f.model);
    assert_eq!(back.history, f.history);
    assert_eq!(back.meta.tasks, f.meta.tasks);
    assert_eq!(back.meta.members, 3);
    assert_eq!(back.meta.hidden, vec![16, 16]);
    let (a, b) = (predict(&f.model), predict(&back.model));
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(
        std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
        0o600
    );
}

#[test]
fn a_context_encoder_is_saved_and_loaded_with_its_model() {
    let dir = harness::TempDir::new("model_encoder").unwrap();
    let path = dir.path().join("enc.safetensors");
    let mut f = file();
    let m = &f.model;
    let (feat, d) = (m.input_dim() - m.latent_dims, m.output_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    f.model.encoder = Some(ContextEncoder::new(
        feat,
        d,
        m.latent_dims,
        vec![8],
        Activation::Silu,
        || rng.random::<f32>() - 0.5,
    ));
    f.save(&path).unwrap();
    let back = ModelFile::load(&path).unwrap();
    assert_eq!(back.meta.encoder_hidden, Some(vec![8]));
    assert_eq!(back.model.encoder, f.model.encoder);
}

fn bytes() -> Vec<u8> {
    let dir = harness::TempDir::new("model_bytes").unwrap();
    let path = dir.path().join("m.safetensors");
    file().save(&path).unwrap();
    std::fs::read(&path).unwrap()
}

fn load(bytes: &[u8]) -> ModelFileError {
    ModelFile::from_bytes(bytes, std::path::Path::new("bad.safetensors")).unwrap_err()
}

#[test]
fn truncated_and_corrupted_files_are_errors_not_panics() {
    let good = bytes();
    for cut in [0, 4, 8, 20, good.len() / 2, good.len() - 1] {
        let e = load(&good[..cut]);
        assert!(
            matches!(e, ModelFileError::Format { .. }),
            "cut at {cut}: {e}"
        );
        assert!(e.to_string().contains("bad.safetensors"));
    }
    // Garble the JSON header's first bytes.
    let mut bad = good.clone();
    for b in &mut bad[8..16] {
        *b = b'#';
    }
    assert!(matches!(load(&bad), ModelFileError::Format { .. }));
    // Every single-byte corruption of the first 300 bytes is an error or a valid file, never a
    // panic.
    for i in 0..300.min(good.len()) {
        let mut b = good.clone();
        b[i] ^= 0x5a;
        let _ = ModelFile::from_bytes(&b, std::path::Path::new("x"));
    }
}

/// Rewrites the JSON metadata with `edit` and re-serialises the file.
fn with_meta(edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    let good = bytes();
    let n = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&good[8..8 + n]).unwrap();
    let meta = header["__metadata__"]["latent_flight.model"]
        .as_str()
        .unwrap()
        .to_owned();
    let mut meta: serde_json::Value = serde_json::from_str(&meta).unwrap();
    edit(&mut meta);
    header["__metadata__"]["latent_flight.model"] = serde_json::Value::String(meta.to_string());
    let h = header.to_string().into_bytes();
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    out.extend(&good[8 + n..]);
    out
}

#[test]
fn a_mismatched_architecture_names_the_tensor() {
    let e = load(&with_meta(|m| m["hidden"] = serde_json::json!([16, 17])));
    match e {
        ModelFileError::Tensor { name, reason, .. } => {
            assert_eq!(name, "layer1.weight");
            assert!(reason.contains("[3, 16, 17]"), "{reason}");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn another_format_version_or_bad_metadata_is_refused() {
    assert!(matches!(
        load(&with_meta(|m| m["format_version"] = 2.into())),
        ModelFileError::Version { found: 2, .. }
    ));
    let e = load(&with_meta(|m| m["activation"] = "tanh".into()));
    assert!(e.to_string().contains("tanh"), "{e}");
    let e = load(&with_meta(|m| m["elites"] = serde_json::json!([7])));
    assert!(e.to_string().contains("elite 7"), "{e}");
    let e = load(&with_meta(|m| m["colour"] = "blue".into()));
    assert!(e.to_string().contains("colour"), "{e}");
}

#[test]
fn a_missing_file_names_the_path() {
    let e = ModelFile::load(std::path::Path::new("/nonexistent/model.safetensors")).unwrap_err();
    assert!(matches!(e, ModelFileError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/model.safetensors"));
}

#[test]
fn mutated_model_files_are_errors_or_models_never_panics() {
    let dir = harness::TempDir::new("model_mutate").unwrap();
    let good = dir.path().join("good.safetensors");
    file().save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let path = dir.path().join("m.safetensors");
    let mut errors = 0;
    for input in harness::mutate::inputs(&bytes, 1_500, 5) {
        std::fs::write(&path, &input).unwrap();
        match ModelFile::load(&path) {
            Ok(m) => assert!(m.model.members() > 0),
            Err(e) => {
                errors += 1;
                assert!(e.to_string().contains("m.safetensors"), "{e}");
            }
        }
    }
    assert!(errors > 1_000, "{errors} of 1500 mutations refused");
}
