//! Pickup → carry → dropoff on the realistic rig with the 2-D latent (issue 15, items 8, 5
//! and 3): `config/pickup-realistic.toml` flown by N models of each kind — structured 2-D
//! latent, unstructured 2-D latent, MBRL with history — each training seed on the task
//! family's data of its own seed plus the drone without payload, every controller
//! ([`Variant`]) on the same flight seeds. The runs file resumes as Table 1's does;
//! [`crate::pickup_report`] makes the tables.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::calibrate::{fingerprint, run_tool, FLIGHT_BINARIES};
use crate::flight::fly_lockstep;
use crate::mission_patch::toml_path;
use crate::table1::pool;
use crate::{runs_file, HarnessError};

/// The mission flown (and the rig its data is collected on).
pub const MISSION: &str = "config/pickup-realistic.toml";
/// Seconds of each flight (the mission's: pickup at 10 s, dropoff at 25 s).
pub const FLIGHT_S: f64 = 40.0;
/// Payloads of the family each training seed collects (`sim_world collect --tasks family`).
pub const FAMILY_TASKS: usize = 12;
/// Episodes of each dataset.
pub const EPISODES: u32 = 20;
/// The probe flown by [`Variant::Probing`]: 3 s of dither after each task change, the
/// `ProbeConfig` defaults otherwise (0.2 sideways and up–down, a 1 s square wave).
pub const PROBE: &str = "[mpc_planner.probe]\nduration_s = 3.0\n";

/// The estimator's settle time of [`Variant::ShortSettle`]: 4 ticks (1 s) left out after
/// each change, the default before this experiment (now 12: twice the velocity loop's
/// integral time, `sim::PayloadDroneParams::integral_time_s`).
pub const SHORT_SETTLE: &str = "settle_ticks = 4\n";

/// How a flight is controlled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The latent inferred online (the method).
    Inferred,
    /// The same with the probe after each task change.
    Probing,
    /// The latent model with z at the prior mean (0, 0): no inference.
    PriorMean,
    /// MBRL with history, no latent.
    History,
    /// The latent inferred with only the first 1 s after each change left out of the
    /// window (the estimator's default is 3 s): whether the change's transient (the drone's
    /// own loop taking up or shedding the weight, which no dataset shows) misleads the
    /// inference.
    ShortSettle,
    /// An unstructured 2-D latent (means learned freely), inferred.
    Unstructured,
}

/// The models a flight may fly, each trained per training seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// Structured 2-D latent (length, mass).
    Structured,
    /// Unstructured 2-D latent.
    Unstructured,
    /// No latent.
    History,
}

impl ModelKind {
    /// Every kind.
    pub const ALL: [ModelKind; 3] = [
        ModelKind::Structured,
        ModelKind::Unstructured,
        ModelKind::History,
    ];

    fn name(self) -> &'static str {
        match self {
            ModelKind::Structured => "latent-2d",
            ModelKind::Unstructured => "unstructured-2d",
            ModelKind::History => "history",
        }
    }

    fn train_args(self) -> &'static [&'static str] {
        match self {
            ModelKind::Structured => &["--latent-dims", "2"],
            ModelKind::Unstructured => &["--latent", "unstructured", "--latent-dims", "2"],
            ModelKind::History => &["--latent", "none"],
        }
    }
}

impl Variant {
    /// Every variant, in the tables' order.
    pub const ALL: [Variant; 6] = [
        Variant::Inferred,
        Variant::Probing,
        Variant::ShortSettle,
        Variant::Unstructured,
        Variant::PriorMean,
        Variant::History,
    ];

    /// Its name in runs files and flight directories.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Inferred => "inferred",
            Variant::Probing => "probing",
            Variant::PriorMean => "prior_mean",
            Variant::History => "history",
            Variant::ShortSettle => "short_settle",
            Variant::Unstructured => "unstructured",
        }
    }

    /// Its name in the report.
    pub fn label(self) -> &'static str {
        match self {
            Variant::Inferred => "inferred latent",
            Variant::Probing => "inferred latent + probe",
            Variant::PriorMean => "latent at the prior mean",
            Variant::History => "MBRL with history",
            Variant::ShortSettle => "inferred latent, 1 s settle",
            Variant::Unstructured => "unstructured 2-D latent",
        }
    }

    /// The model it flies.
    pub fn model(self) -> ModelKind {
        match self {
            Variant::History => ModelKind::History,
            Variant::Unstructured => ModelKind::Unstructured,
            _ => ModelKind::Structured,
        }
    }

    /// Whether its latent is scored against the structured labels.
    pub fn scores_latent(self) -> bool {
        matches!(
            self,
            Variant::Inferred | Variant::Probing | Variant::ShortSettle
        )
    }

    /// The mission patch of the variant with `model`, on flight seed `seed`.
    fn patch(self, model: &Path, seed: u64) -> String {
        let m = toml_path(model);
        let (controller, extra) = match self {
            Variant::Inferred | Variant::Unstructured => ("latent", String::new()),
            Variant::Probing => ("latent", PROBE.to_owned()),
            Variant::ShortSettle => ("latent", String::new()),
            Variant::PriorMean => ("known_latent", String::new()),
            Variant::History => ("history", String::new()),
        };
        let mut s =
            format!("[model]\npath = {m}\n\n[mpc_planner]\ncontroller = \"{controller}\"\n");
        if self == Variant::PriorMean {
            s += "known_latent = [0.0, 0.0]\n";
        }
        let processes = if controller == "latent" {
            s += "\n[latent_estimator]\n";
            if self == Variant::ShortSettle {
                s += SHORT_SETTLE;
            }
            r#"["logger", "latent_estimator", "mpc_planner", "sim_world"]"#
        } else {
            r#"["logger", "mpc_planner", "sim_world"]"#
        };
        s += &extra;
        s + &format!("\n[launch]\nprocesses = {processes}\nseed = {seed}\n")
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct PickupPlan {
    /// The workspace (the mission is relative to it).
    pub root: PathBuf,
    /// Data, models and flights, under the build's fingerprint.
    pub work_dir: PathBuf,
    /// The built binaries.
    pub bin: PathBuf,
    /// The runs file (`results/pickup-realistic/runs.jsonl`).
    pub runs_file: PathBuf,
    /// Training seeds (each its own data and models).
    pub model_seeds: Vec<u64>,
    /// Flight seeds, the same for every variant and model.
    pub flight_seeds: Vec<u64>,
    /// Flights (and trainings) at a time.
    pub workers: usize,
}

/// One task epoch of a flight, as `analyze --json` gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRun {
    /// Seconds of estimates in it.
    pub duration_s: f64,
    /// Its true latent (the label).
    pub truth: Option<Vec<f64>>,
    /// The last estimate in it.
    pub last: Vec<f64>,
    /// Seconds to within 0.25 for good in every dimension (`None`: not).
    pub converged_s: Option<f64>,
    /// The same per dimension.
    pub converged_dim_s: Vec<Option<f64>>,
}

/// One flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PickupRun {
    /// [`Variant::name`].
    pub variant: Variant,
    /// Training seed of the model.
    pub model_seed: u64,
    /// Flight seed.
    pub flight_seed: u64,
    /// Mean tracking error of the whole flight.
    pub error_px: Option<f64>,
    /// What went wrong (analyze's failures).
    pub failures: Vec<String>,
    /// Missed deadlines (a flight with any is not the deterministic one).
    pub missed_deadlines: u64,
    /// Mean tracking error per task phase (no payload, carrying, dropped off).
    pub phase_error_px: Vec<Option<f64>>,
    /// The latent per task epoch (the same phases; empty without inference).
    pub epochs: Vec<EpochRun>,
    /// Build fingerprint of the binaries that flew it.
    pub build: String,
}

impl PickupRun {
    fn key(&self) -> (Variant, u64, u64) {
        (self.variant, self.model_seed, self.flight_seed)
    }
}

fn err(what: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{what}: {e}"))
}

/// The fingerprint of the mission and the binaries the flights depend on.
pub fn build(plan: &PickupPlan) -> Result<String, HarnessError> {
    let mut binaries = FLIGHT_BINARIES.to_vec();
    binaries.push("latent_estimator");
    fingerprint(&plan.root.join(MISSION), &plan.bin, &binaries)
}

/// The datasets of training seed `seed`: the family's payloads and the empty drone.
fn ensure_data(plan: &PickupPlan, dir: &Path, seed: u64) -> Result<Vec<PathBuf>, HarnessError> {
    let data = dir.join(format!("data/seed{seed}"));
    let done = data.join("done");
    if !done.exists() {
        eprintln!("pickup: collecting data, seed {seed}");
        let tasks = FAMILY_TASKS.to_string();
        for args in [
            &["--tasks", "family", "--family-tasks", tasks.as_str()][..],
            &["--tasks", "empty"][..],
        ] {
            run_tool(
                Command::new(plan.bin.join("sim_world"))
                    .arg("--config")
                    .arg(plan.root.join(MISSION))
                    .args(["collect", "--force", "--quiet", "--seed", &seed.to_string()])
                    .args(["--episodes", &EPISODES.to_string()])
                    .args(args)
                    .arg("--out-dir")
                    .arg(&data),
                "sim_world collect",
            )?;
        }
        std::fs::write(&done, "").map_err(|e| err(&done.display().to_string(), e))?;
    }
    let mut sets: Vec<PathBuf> = std::fs::read_dir(&data)
        .map_err(|e| err(&data.display().to_string(), e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    sets.sort();
    Ok(sets)
}

fn model_path(dir: &Path, kind: ModelKind, seed: u64) -> PathBuf {
    dir.join(format!("models/{}-seed{seed}.safetensors", kind.name()))
}

/// The model (2-D structured latent, or none) of training seed `seed`, trained once.
fn ensure_model(
    plan: &PickupPlan,
    dir: &Path,
    kind: ModelKind,
    seed: u64,
) -> Result<PathBuf, HarnessError> {
    let path = model_path(dir, kind, seed);
    if path.exists() {
        return Ok(path);
    }
    let sets = ensure_data(plan, dir, seed)?;
    eprintln!("pickup: training {} seed {seed}", kind.name());
    let partial = path.with_extension("partial.safetensors");
    let mut cmd = Command::new(plan.bin.join("train"));
    cmd.args(kind.train_args());
    for s in &sets {
        cmd.arg("--data").arg(s);
    }
    run_tool(
        cmd.args(["--quiet", "--seed", &seed.to_string()])
            .arg("--out")
            .arg(&partial),
        "train",
    )?;
    std::fs::rename(&partial, &path).map_err(|e| err(&path.display().to_string(), e))?;
    Ok(path)
}

/// A number or list of numbers of `analyze --json`.
fn nums(v: &serde_json::Value) -> Vec<Option<f64>> {
    match v {
        serde_json::Value::Array(a) => a.iter().map(serde_json::Value::as_f64).collect(),
        x => vec![x.as_f64()],
    }
}

impl EpochRun {
    fn from_analysis(e: &serde_json::Value) -> Self {
        let list = |k: &str| {
            nums(&e[k])
                .into_iter()
                .map(|x| x.unwrap_or(f64::NAN))
                .collect()
        };
        Self {
            duration_s: e["duration_s"].as_f64().unwrap_or(0.0),
            truth: (!e["truth"].is_null()).then(|| list("truth")),
            last: list("last"),
            converged_s: e["converged_s"].as_f64(),
            converged_dim_s: nums(&e["converged_dim_s"]),
        }
    }
}

fn fly(
    plan: &PickupPlan,
    dir: &Path,
    build: &str,
    &(variant, model_seed, flight_seed): &(Variant, u64, u64),
) -> Result<PickupRun, HarnessError> {
    let model = model_path(dir, variant.model(), model_seed);
    let patch = variant.patch(&model, flight_seed);
    let slug = format!("{}-m{model_seed}-s{flight_seed}", variant.name());
    let flown = fly_lockstep(
        &plan.root.join(MISSION),
        &patch,
        FLIGHT_S,
        &dir.join("flights").join(slug),
        &plan.bin,
    )?;
    let a = &flown.analysis;
    let epochs = a["epochs"]
        .as_array()
        .map(|e| e.iter().map(EpochRun::from_analysis).collect())
        .unwrap_or_default();
    Ok(PickupRun {
        variant,
        model_seed,
        flight_seed,
        error_px: a["tracking_error_px"].as_f64(),
        failures: a["failures"]
            .as_array()
            .map(|f| {
                f.iter()
                    .filter_map(|x| x.as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default(),
        missed_deadlines: a["missed_deadlines"].as_u64().unwrap_or(0),
        phase_error_px: nums(&a["phase_error_px"]),
        epochs,
        build: build.to_owned(),
    })
}

/// Trains what is missing, then flies every flight the runs file lacks, `plan.workers` at
/// a time, each appended as it lands (another build's file is moved aside first). Returns
/// every run of the file.
pub fn run(plan: &PickupPlan, stop: &AtomicBool) -> Result<Vec<PickupRun>, HarnessError> {
    let build = build(plan)?;
    let dir = plan.work_dir.join(&build);
    let mut done =
        runs_file::read_of_build(&plan.runs_file, &build, |r: &PickupRun| &r.build, "pickup")?;
    let todo: Vec<(Variant, u64, u64)> = Variant::ALL
        .iter()
        .flat_map(|&v| {
            plan.model_seeds
                .iter()
                .flat_map(move |&m| plan.flight_seeds.iter().map(move |&s| (v, m, s)))
        })
        .filter(|k| !done.iter().any(|r| r.key() == *k))
        .collect();
    eprintln!(
        "pickup: {} flights recorded, {} to fly",
        done.len(),
        todo.len()
    );
    for &seed in &plan.model_seeds {
        ensure_data(plan, &dir, seed)?;
    }
    let trainings: Vec<(ModelKind, u64)> = plan
        .model_seeds
        .iter()
        .flat_map(|&s| ModelKind::ALL.map(|k| (k, s)))
        .collect();
    pool(
        plan.workers,
        stop,
        &trainings,
        |&(kind, s)| ensure_model(plan, &dir, kind, s),
        |_| Ok(()),
    )?;
    let total = todo.len();
    let mut landed = 0;
    pool(
        plan.workers,
        stop,
        &todo,
        |k| fly(plan, &dir, &build, k),
        |r: PickupRun| {
            runs_file::append(&plan.runs_file, &r)?;
            landed += 1;
            eprintln!(
                "pickup: [{landed}/{total}] {} m{} s{}: {}",
                r.variant.name(),
                r.model_seed,
                r.flight_seed,
                r.error_px.map_or_else(
                    || format!("failed ({})", r.failures.join(", ")),
                    |e| format!("{e:.1} px")
                )
            );
            done.push(r);
            Ok(())
        },
    )?;
    Ok(done)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn each_variant_patches_its_controller_model_and_process_set() {
        let m = Path::new("/m/latent.safetensors");
        let t = |v: Variant| v.patch(m, 5).parse::<toml::Table>().unwrap();
        let probing = t(Variant::Probing);
        assert_eq!(
            probing["mpc_planner"]["controller"].as_str(),
            Some("latent")
        );
        assert_eq!(
            probing["mpc_planner"]["probe"]["duration_s"].as_float(),
            Some(3.0)
        );
        assert_eq!(
            probing["model"]["path"].as_str(),
            Some("/m/latent.safetensors")
        );
        assert!(t(Variant::Inferred)["mpc_planner"].get("probe").is_none());
        let settled = t(Variant::ShortSettle);
        assert_eq!(
            settled["latent_estimator"]["settle_ticks"].as_integer(),
            Some(4)
        );
        assert!(t(Variant::Inferred)["latent_estimator"]
            .get("settle_ticks")
            .is_none());
        let prior = t(Variant::PriorMean);
        assert_eq!(
            prior["mpc_planner"]["controller"].as_str(),
            Some("known_latent")
        );
        assert_eq!(
            prior["mpc_planner"]["known_latent"]
                .as_array()
                .unwrap()
                .len(),
            2
        );
        assert!(prior.get("latent_estimator").is_none());
        let history = t(Variant::History);
        assert_eq!(history["launch"]["processes"].as_array().unwrap().len(), 3);
        assert_eq!(history["launch"]["seed"].as_integer(), Some(5));
        assert_eq!(
            history["mpc_planner"]["controller"].as_str(),
            Some("history")
        );
    }

    #[test]
    fn an_epoch_is_read_from_analyze_json() {
        let e: serde_json::Value = serde_json::from_str(
            r#"{"epoch":1,"duration_s":14.75,"truth":[0.0,-0.1429],"last":[-1.36,1.45],
                "converged_s":null,"converged_dim_s":[null,6.5]}"#,
        )
        .unwrap();
        let r = EpochRun::from_analysis(&e);
        assert_eq!(r.truth, Some(vec![0.0, -0.1429]));
        assert_eq!(r.converged_dim_s, vec![None, Some(6.5)]);
        assert_eq!(r.converged_s, None);
    }
}
