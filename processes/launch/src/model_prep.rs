//! The mission's model, made on first use: a mission whose `[model]` file is absent (and
//! says `missing = "train"`, the default) gets datasets from the simulator on its own rig
//! (`sim_world collect`, 18 cm and 30 cm strings, seed 1; reused when present) and a model
//! trained on them, cached where the mission names it.

use std::path::{Path, PathBuf};
use std::process::Command;

use runtime::config::{MissingModel, MissionFile, ModelConfig};

use crate::LaunchError;

/// The datasets a first-run model is trained on, in its data directory.
pub const FIRST_RUN_DATASETS: [&str; 2] = ["collect-18cm-seed1.mcap", "collect-30cm-seed1.mcap"];

/// Where a model's training data is cached: `data/<model name>/` beside the directory
/// holding the model (`models/latent.safetensors` → `data/latent/`), so that models of
/// different rigs never share data.
pub fn data_dir(model: &Path) -> PathBuf {
    let stem = model.file_stem().unwrap_or_default();
    let models = model.parent().unwrap_or(Path::new("."));
    models.parent().unwrap_or(models).join("data").join(stem)
}

/// The processes that load `[model]`.
const MODEL_USERS: &[&str] = &["latent_estimator", "mpc_planner"];

/// Makes sure the mission's model exists (training it if the mission allows); its path, or
/// `None` for a mission without `[model]`. `bin_dir` holds `sim_world` and `train`.
pub fn ensure_model(mission: &MissionFile, bin_dir: &Path) -> Result<Option<PathBuf>, LaunchError> {
    let Some(ModelConfig { path, missing }) = mission.model_if_any()? else {
        return Ok(None);
    };
    // The drone side of a split run keeps the rig's `[model]` but runs neither user of it.
    let processes = mission.launch()?.processes;
    if !processes.iter().any(|p| MODEL_USERS.contains(&p.as_str())) {
        return Ok(None);
    }
    if path.exists() {
        return Ok(Some(path));
    }
    let fail = |message: String| LaunchError::Model {
        path: path.clone(),
        message,
    };
    if missing == MissingModel::Require {
        return Err(fail(
            "no such file, and the mission says `missing = \"require\"`".into(),
        ));
    }
    eprintln!(
        "launch: no model at {}: collecting data and training one (once)",
        path.display()
    );
    let data = data_dir(&path);
    let sets = FIRST_RUN_DATASETS.map(|f| data.join(f));
    if !sets.iter().all(|s| s.exists()) {
        let mut collect = Command::new(bin_dir.join("sim_world"));
        collect
            .arg("--config")
            .arg(mission.path())
            .arg("collect")
            .arg("--out-dir")
            .arg(&data)
            .args(["--seed", "1", "--force"]);
        run(&mut collect, "sim_world collect").map_err(fail)?;
    }
    let mut train = Command::new(bin_dir.join("train"));
    for s in &sets {
        train.arg("--data").arg(s);
    }
    train.arg("--out").arg(&path);
    run(&mut train, "train").map_err(fail)?;
    Ok(Some(path))
}

/// Runs `cmd` to its end, its output the terminal's; an error naming `what` unless it
/// exited 0.
fn run(cmd: &mut Command, what: &str) -> Result<(), String> {
    // Progress on stderr: stdout is the run's (its `log:` line).
    let status = cmd
        .stdout(std::io::stderr())
        .status()
        .map_err(|e| format!("{what}: {e}"))?;
    match status.success() {
        true => Ok(()),
        false => Err(format!("{what} failed ({status})")),
    }
}
