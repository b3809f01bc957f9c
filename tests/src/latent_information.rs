//! How much each effect of the realistic rig leaves for the latent to infer (issue 15): for
//! the ideal rig, the realistic rig, the realistic rig without each effect and the ideal rig
//! with each effect alone, the mission's data are collected on that rig (seed 1), a latent
//! model is trained on them, and on flights it has not seen (seed 2) the exact grid
//! posterior's convergence and the per-row evidence between the strings are measured
//! (`inference_sweep --grid-only`). Inference is not the question here (the variational
//! posterior tracks the grid, `results/inference_sweep-*.md`): this is what the model's
//! likelihood can tell.
//!
//! Each variant's data, model and result live in `work_dir/<variant>/`; a rerun reuses them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::calibrate::{all_effects_off, run_tool, EFFECTS_OFF};
use crate::mission_patch::{merge, write_patched};
use crate::HarnessError;

/// What one run needs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The realistic mission (its rig and explorer).
    pub mission: PathBuf,
    /// Where the variants' data, models and results go.
    pub work_dir: PathBuf,
    /// The binaries (`sim_world`, `train`, `inference_sweep`).
    pub bin: PathBuf,
    /// Variants measured at once.
    pub workers: usize,
}

/// One rig variant: its name, the patch over the mission, and how its model is trained
/// and read.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Row name.
    pub name: String,
    /// TOML merged over the mission.
    pub patch: String,
    /// Training episodes per string (`sim_world collect --episodes`).
    pub episodes: u32,
    /// Extra `train` flags.
    pub train_args: Vec<String>,
    /// Extra `inference_sweep` flags.
    pub sweep_args: Vec<String>,
}

impl Variant {
    /// The mission's rig with `patch`, trained and read with the defaults.
    fn rig(name: String, patch: String) -> Self {
        Self {
            name,
            patch,
            episodes: TRAIN_EPISODES,
            train_args: Vec::new(),
            sweep_args: Vec::new(),
        }
    }

    /// The realistic rig with other training or inference.
    fn realistic(name: &str, episodes: u32, train: &[&str], sweep: &[&str]) -> Self {
        Self {
            name: name.into(),
            patch: String::new(),
            episodes,
            train_args: train.iter().map(|a| (*a).to_owned()).collect(),
            sweep_args: sweep.iter().map(|a| (*a).to_owned()).collect(),
        }
    }
}

/// Training episodes per string, as `sim_world collect`'s default (the paper's ~10,000
/// transitions per string).
pub const TRAIN_EPISODES: u32 = 67;

/// The effects of [`EFFECTS_OFF`] (its rows after the first), by name.
pub const EFFECTS: [&str; 7] = [
    "command path (Wi-Fi, onboard grid, planning latency)",
    "camera latency, blur, outliers",
    "tracker noise (2 px, 25 % area)",
    "Tello loop (deadband, drift, per-flight spread, heading)",
    "downwash",
    "battery and thrust limit",
    "wind (0.15 m/s)",
];

/// The variants: ideal, realistic, then per effect "without" and "alone".
pub fn variants() -> Vec<Variant> {
    let mut out = vec![
        Variant::rig("ideal (every effect off)".into(), all_effects_off()),
        Variant::rig("realistic".into(), String::new()),
    ];
    for (i, ((_, off), what)) in EFFECTS_OFF.iter().skip(1).zip(EFFECTS).enumerate() {
        let i = i + 1;
        out.push(Variant::rig(
            format!("realistic without {what}"),
            (*off).to_owned(),
        ));
        // Every other effect off: this one alone.
        let mut others = toml::Table::new();
        for (j, (_, patch)) in EFFECTS_OFF.iter().enumerate().skip(1) {
            if j != i {
                if let Ok(t) = patch.parse::<toml::Table>() {
                    merge(&mut others, t);
                }
            }
        }
        out.push(Variant::rig(
            format!("ideal with only {what}"),
            others.to_string(),
        ));
    }
    // What training and inference can do about it on the realistic rig.
    out.extend([
        Variant::realistic("realistic, 4× the data", 4 * TRAIN_EPISODES, &[], &[]),
        Variant::realistic(
            "realistic, history 2 (not 10)",
            TRAIN_EPISODES,
            &["--history", "2"],
            &[],
        ),
        Variant::realistic(
            "realistic, history dropout 0.3",
            TRAIN_EPISODES,
            &["--history-dropout", "0.3"],
            &[],
        ),
        Variant::realistic(
            "realistic, Huber likelihood (k = 2) in inference",
            TRAIN_EPISODES,
            &[],
            &["--huber-k", "2"],
        ),
    ]);
    out
}

/// The directory name of a variant.
fn slug(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
}

/// A variant's measurements (`inference_sweep --json`).
#[derive(Debug, Clone)]
pub struct Measured {
    /// The variant.
    pub variant: Variant,
    /// What `inference_sweep` wrote.
    pub json: serde_json::Value,
}

/// Collects, trains and measures one variant (each step skipped when its output exists).
fn measure(plan: &Plan, variant: &Variant) -> Result<Measured, HarnessError> {
    let dir = plan.work_dir.join(slug(&variant.name));
    std::fs::create_dir_all(&dir).map_err(|e| HarnessError(format!("{}: {e}", dir.display())))?;
    let mission = dir.join("mission.toml");
    write_patched(&plan.mission, &variant.patch, &mission)?;
    let data = |split: &str, seed: u64| -> Result<[PathBuf; 2], HarnessError> {
        let out = dir.join(split);
        let sets = ["18", "30"].map(|cm| out.join(format!("collect-{cm}cm-seed{seed}.mcap")));
        if !sets.iter().all(|p| p.exists()) {
            let episodes = if split == "train" {
                variant.episodes
            } else {
                8
            };
            run_tool(
                Command::new(plan.bin.join("sim_world"))
                    .arg("--config")
                    .arg(&mission)
                    .args(["collect", "--force", "--quiet", "--seed", &seed.to_string()])
                    .args(["--episodes", &episodes.to_string(), "--out-dir"])
                    .arg(&out),
                &format!("{}: sim_world collect", variant.name),
            )?;
        }
        Ok(sets)
    };
    let train = data("train", 1)?;
    let held = data("heldout", 2)?;
    let model = dir.join("latent.safetensors");
    if !model.exists() {
        run_tool(
            Command::new(plan.bin.join("train"))
                .args(["--quiet", "--data"])
                .arg(&train[0])
                .arg("--data")
                .arg(&train[1])
                .arg("--out")
                .arg(&model)
                .args(&variant.train_args),
            &format!("{}: train", variant.name),
        )?;
    }
    let json = dir.join("evidence.json");
    if !json.exists() {
        run_tool(
            Command::new(plan.bin.join("inference_sweep"))
                .args(["--grid-only", "--episodes", "8", "--ticks", "100"])
                .arg("--model")
                .arg(&model)
                .arg("--data")
                .arg(&held[0])
                .arg("--data")
                .arg(&held[1])
                .arg("--json")
                .arg(&json)
                .args(&variant.sweep_args),
            &format!("{}: inference_sweep", variant.name),
        )?;
    }
    let text = std::fs::read_to_string(&json)
        .map_err(|e| HarnessError(format!("{}: {e}", json.display())))?;
    let json = serde_json::from_str(&text)
        .map_err(|e| HarnessError(format!("{}: {e}", json.display())))?;
    Ok(Measured {
        variant: variant.clone(),
        json,
    })
}

/// Measures every variant, `plan.workers` at a time (each a chain of processes).
pub fn run(plan: &Plan) -> Result<Vec<Measured>, HarnessError> {
    let all = variants();
    let (jobs, queue) = crossbeam_channel::unbounded();
    for (i, v) in all.iter().enumerate() {
        let _ = jobs.send((i, v.clone()));
    }
    drop(jobs);
    let mut results: Vec<Option<Result<Measured, HarnessError>>> =
        (0..all.len()).map(|_| None).collect();
    let (done, finished) = crossbeam_channel::unbounded();
    std::thread::scope(|s| {
        for _ in 0..plan.workers.max(1) {
            let (queue, done) = (queue.clone(), done.clone());
            s.spawn(move || {
                for (i, v) in queue.iter() {
                    eprintln!("latent_information: {}", v.name);
                    let _ = done.send((i, measure(plan, &v)));
                }
            });
        }
    });
    drop(done);
    for (i, r) in finished.iter() {
        results[i] = Some(r);
    }
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(HarnessError("a variant was not measured".into()))))
        .collect()
}

/// The evidence (mean nats per row) of `dataset` against the other string.
fn evidence(m: &Measured, dataset: &str) -> Option<(f64, Option<f64>)> {
    m.json["evidence"].as_array()?.iter().find_map(|e| {
        (e["dataset"].as_str()? == dataset)
            .then(|| (e["mean_nats"].as_f64(), e["rows_to_decide"].as_f64()))
            .and_then(|(m, r)| Some((m?, r)))
    })
}

/// The grid's convergence: (median time within for good in s, ∞ if over half never; share
/// within at the end).
fn convergence(m: &Measured) -> (f64, usize, usize) {
    let runs = m.json["grid"].as_array().cloned().unwrap_or_default();
    let mut good: Vec<f64> = runs
        .iter()
        .map(|r| r["within_for_good_s"].as_f64().unwrap_or(f64::INFINITY))
        .collect();
    good.sort_by(f64::total_cmp);
    let within = good.iter().filter(|g| g.is_finite()).count();
    (
        good.get(good.len() / 2).copied().unwrap_or(f64::NAN),
        within,
        good.len(),
    )
}

/// `results/latent_information.md`, its last line a `BENCH` line.
pub fn markdown(measured: &[Measured], mission: &Path) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# What the rig leaves for the latent to infer\n");
    let _ = writeln!(
        s,
        "`scripts/latent_information.sh` (`harness::latent_information`). Per rig variant of \
         `{}`: data collected on that rig (67 episodes per string, seed 1, unless the row says \
         otherwise), a structured latent model trained on them (`train` defaults, unless the \
         row says otherwise), then on 8 unseen flights per string (seed \
         2) the **exact** (grid) posterior, 100 ticks (25 s) each, and the evidence per row: \
         NLL at the other string's latent minus NLL at the flight's own (nats; the posterior \
         weighs it ×10, β = 0.1). Rows to decide = (2 sd / mean)², the window at which the \
         summed evidence stands two standard deviations from zero; at 4 rows a second.\n",
        mission.display()
    );
    let _ = writeln!(
        s,
        "| rig | evidence 18 cm (nats/row) | rows to decide | evidence 30 cm | rows to decide | exact posterior within 0.25 for good (median s) | within at the end |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    let cell = |e: Option<(f64, Option<f64>)>| match e {
        Some((m, Some(r))) => (format!("{m:.3}"), format!("{r:.0}")),
        Some((m, None)) => (format!("{m:.3}"), "never".into()),
        None => ("–".into(), "–".into()),
    };
    let mut realistic = (f64::NAN, f64::NAN);
    let mut ideal = (f64::NAN, f64::NAN);
    for m in measured {
        let (e18, r18) = cell(evidence(m, "string 0.18 m"));
        let (e30, r30) = cell(evidence(m, "string 0.3 m"));
        let (good, within, n) = convergence(m);
        let _ = writeln!(
            s,
            "| {} | {e18} | {r18} | {e30} | {r30} | {good:.2} | {within}/{n} |",
            m.variant.name
        );
        let mean = [evidence(m, "string 0.18 m"), evidence(m, "string 0.3 m")]
            .iter()
            .filter_map(|e| e.map(|e| e.0))
            .sum::<f64>()
            / 2.0;
        if m.variant.name == "realistic" {
            realistic = (mean, good);
        } else if m.variant.name.starts_with("ideal (") {
            ideal = (mean, good);
        }
    }
    let _ = writeln!(
        s,
        "\nBENCH latent_information variants={} ideal_nats_per_row={:.3} realistic_nats_per_row={:.3} ideal_converge_s={:.2} realistic_converge_s={:.2}",
        measured.len(),
        ideal.0,
        realistic.0,
        ideal.1,
        realistic.1
    );
    s
}
