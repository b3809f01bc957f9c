//! The calibration of the realistic rig against the paper's real Tello (issue 14): the two
//! baselines whose real-rig errors the paper reports, MBRL with history (H = 10) and a PID,
//! flown on circle / square / figure-8 × 18 / 30 cm in lockstep through the real processes,
//! against Table 1's values (DESIGN.md §1).
//!
//! - Data: `sim_world collect` on the mission's rig (18 and 30 cm, seed 1).
//! - MBRL with history: one model per training seed (`train --latent none --seed S`), each
//!   flown on every flight seed: model-to-model variance is part of the spread.
//! - PID: tuned honestly by a coordinate sweep of its gains on the same three paths with a
//!   flight seed that is never scored ([`TUNING_SEED`]); the best mean error is kept.
//! - An effect budget: one history flight with each effect of the rig switched off, so the
//!   report says how much each effect adds.
//!
//! Every flight's `analyze --json` is kept in `work_dir/runs/NAME.json`; a rerun reuses them
//! (the full run resumes where it stopped).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::flight::fly_lockstep;
use crate::mission_patch::toml_path;
use crate::HarnessError;

/// The paths of Table 1 and their flight time (approach plus one lap at one waypoint a tick).
pub const PATHS: [(&str, f64); 3] = [
    ("circle", 6.0 + 50.0 * 0.25),
    ("square", 6.0 + 56.0 * 0.25),
    ("figure8", 6.0 + 80.0 * 0.25),
];

/// The strings: (name, length in m, latent label).
pub const STRINGS: [(&str, f64, f32); 2] = [("18cm", 0.18, -1.0), ("30cm", 0.30, 1.0)];

/// Table 1 of the paper (real Tello, mean pixel error): (path, string, MBRL with history,
/// PID), DESIGN.md §1.
pub const PAPER: [(&str, &str, f64, f64); 6] = [
    ("circle", "18cm", 40.0, 70.6),
    ("circle", "30cm", 42.4, 68.0),
    ("square", "18cm", 32.4, 65.8),
    ("square", "30cm", 39.3, 69.5),
    ("figure8", "18cm", 34.2, 90.2),
    ("figure8", "30cm", 41.0, 86.4),
];

/// The flight seed of the PID sweep: never one of the scored seeds.
pub const TUNING_SEED: u64 = 1000;

/// PID gains as the sweep moves them: (kp, ki, kd) of u and v, kp of the area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Proportional gain of u and v.
    pub kp: f32,
    /// Integral gain of u and v.
    pub ki: f32,
    /// Derivative gain of u and v.
    pub kd: f32,
    /// Proportional gain of the area.
    pub kp_area: f32,
}

impl Gains {
    /// `mbrl::planning::controllers::PidGains::default()`'s values.
    pub const START: Gains = Gains {
        kp: 2.0,
        ki: 0.1,
        kd: 0.8,
        kp_area: 400.0,
    };

    /// The `[mpc_planner.pid]` table.
    pub fn toml(&self) -> String {
        format!(
            "[mpc_planner.pid]\nkp = [{0}, {0}, {1}]\nki = [{2}, {2}, 0.0]\nkd = [{3}, {3}, 0.0]\n",
            self.kp, self.kp_area, self.ki, self.kd
        )
    }

    fn name(&self) -> String {
        format!(
            "kp{}-ki{}-kd{}-ka{}",
            self.kp, self.ki, self.kd, self.kp_area
        )
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The mission whose rig is calibrated (`config/default.toml`).
    pub mission: PathBuf,
    /// Data, models, flights and their analyses.
    pub work_dir: PathBuf,
    /// The built binaries.
    pub bin: PathBuf,
    /// Scored flight seeds.
    pub flight_seeds: Vec<u64>,
    /// Training seeds of the history models.
    pub model_seeds: Vec<u64>,
    /// The sweep's values per gain (coarser in a quick run).
    pub sweep: Sweep,
}

/// The values the coordinate sweep tries for each gain, in order kp, kd, ki, kp_area.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// kp of u and v.
    pub kp: Vec<f32>,
    /// kd of u and v.
    pub kd: Vec<f32>,
    /// ki of u and v.
    pub ki: Vec<f32>,
    /// kp of the area.
    pub kp_area: Vec<f32>,
}

impl Sweep {
    /// The full sweep.
    pub fn full() -> Self {
        Self {
            kp: vec![1.0, 2.0, 4.0, 6.0, 8.0, 11.0, 15.0],
            kd: vec![0.0, 1.6, 3.2, 6.4, 10.0],
            ki: vec![0.0, 0.1, 0.25],
            kp_area: vec![100.0, 200.0, 400.0, 1000.0],
        }
    }

    /// A coarse sweep for `--quick`.
    pub fn quick() -> Self {
        Self {
            kp: vec![2.0, 4.0],
            kd: vec![0.8, 2.0],
            ki: vec![0.1],
            kp_area: vec![400.0],
        }
    }
}

/// One scored flight.
#[derive(Debug, Clone)]
pub struct Run {
    /// `history` or `pid`.
    pub controller: &'static str,
    /// Path name.
    pub path: &'static str,
    /// String name.
    pub string: &'static str,
    /// Training seed (history), 0 for PID.
    pub model_seed: u64,
    /// Flight seed.
    pub flight_seed: u64,
    /// Mean tracking error, px (`None`: the flight failed).
    pub error_px: Option<f64>,
}

/// The sweep's points and the chosen gains.
#[derive(Debug, Clone)]
pub struct SweepResult {
    /// Every point tried: gains and the error on each path (px), in order.
    pub points: Vec<(Gains, Vec<Option<f64>>)>,
    /// The best.
    pub chosen: Gains,
}

/// The whole report's data.
#[derive(Debug, Clone)]
pub struct Report {
    /// Scored flights.
    pub runs: Vec<Run>,
    /// The PID sweep.
    pub sweep: SweepResult,
    /// The effect budget: (rig variant, error px).
    pub budget: Vec<(String, Option<f64>)>,
    /// Flight seeds and model seeds (for the text).
    pub seeds: (usize, usize),
}

fn err(what: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{what}: {e}"))
}

/// Runs a tool to its end; its stderr is the error when it fails.
pub(crate) fn run_tool(cmd: &mut Command, what: &str) -> Result<(), HarnessError> {
    // Its own process group: a Ctrl-C meant for the driver does not cut a training short.
    std::os::unix::process::CommandExt::process_group(cmd, 0);
    let out = cmd.output().map_err(|e| err(what, e))?;
    if !out.status.success() {
        return Err(HarnessError(format!(
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(())
}

/// The datasets of the mission's rig, collected once.
fn ensure_data(plan: &Plan) -> Result<[PathBuf; 2], HarnessError> {
    let dir = plan.work_dir.join("data");
    let sets = ["18", "30"].map(|cm| dir.join(format!("collect-{cm}cm-seed1.mcap")));
    if sets.iter().all(|p| p.exists()) {
        return Ok(sets);
    }
    eprintln!("calibrate: collecting data on the mission's rig");
    run_tool(
        Command::new(plan.bin.join("sim_world"))
            .arg("--config")
            .arg(&plan.mission)
            .args(["collect", "--seed", "1", "--force", "--quiet", "--out-dir"])
            .arg(&dir),
        "sim_world collect",
    )?;
    Ok(sets)
}

/// The history model of training seed `seed`, trained once.
fn ensure_model(plan: &Plan, data: &[PathBuf; 2], seed: u64) -> Result<PathBuf, HarnessError> {
    let path = plan
        .work_dir
        .join(format!("models/history-seed{seed}.safetensors"));
    if path.exists() {
        return Ok(path);
    }
    eprintln!("calibrate: training MBRL with history, seed {seed}");
    run_tool(
        Command::new(plan.bin.join("train"))
            .args(["--latent", "none", "--quiet", "--seed", &seed.to_string()])
            .arg("--data")
            .arg(&data[0])
            .arg("--data")
            .arg(&data[1])
            .arg("--out")
            .arg(&path),
        "train",
    )?;
    Ok(path)
}

/// The patch that flies `controller` on a cell, with `extra` (TOML) merged over it.
fn cell_patch(controller: &str, path: &str, string: &str, seed: u64, extra: &str) -> String {
    let base = cell_base(controller, path, string, seed);
    let (Ok(mut table), Ok(extra)) = (base.parse::<toml::Table>(), extra.parse::<toml::Table>())
    else {
        // Not TOML: left for the mission's parser to report.
        return format!("{base}\n{extra}");
    };
    crate::mission_patch::merge(&mut table, extra);
    table.to_string()
}

fn cell_base(controller: &str, path: &str, string: &str, seed: u64) -> String {
    let (_, length, label) = STRINGS
        .iter()
        .find(|s| s.0 == string)
        .copied()
        .unwrap_or(STRINGS[1]);
    format!(
        "[launch]\nprocesses = [\"logger\", \"mpc_planner\", \"sim_world\"]\nseed = {seed}\n\n\
         [sim_world.world]\nlatent = [{label}]\n\n[sim_world.world.drone]\n\
         string_length_m = {length}\n\n[mpc_planner]\ncontroller = \"{controller}\"\n\
         path = \"{path}\"\n"
    )
}

fn path_seconds(path: &str) -> f64 {
    PATHS.iter().find(|p| p.0 == path).map_or(20.0, |p| p.1)
}

/// Flies (or reads back) the flight `name`; its mean tracking error.
fn flight(plan: &Plan, name: &str, path: &str, patch: &str) -> Result<Option<f64>, HarnessError> {
    let cached = plan.work_dir.join("runs").join(format!("{name}.json"));
    let analysis: serde_json::Value = match std::fs::read_to_string(&cached) {
        Ok(text) => serde_json::from_str(&text).map_err(|e| err(name, e))?,
        Err(_) => {
            let dir = plan.work_dir.join("flights").join(name);
            let flown = fly_lockstep(&plan.mission, patch, path_seconds(path), &dir, &plan.bin)?;
            std::fs::create_dir_all(plan.work_dir.join("runs")).map_err(|e| err("runs", e))?;
            std::fs::write(&cached, flown.analysis.to_string())
                .map_err(|e| err(&cached.display().to_string(), e))?;
            flown.analysis
        }
    };
    let failed = analysis["failures"]
        .as_array()
        .is_some_and(|f| !f.is_empty());
    let e = analysis["tracking_error_px"].as_f64().filter(|_| !failed);
    eprintln!(
        "calibrate: {name}: {}",
        e.map_or("failed".into(), |e| format!("{e:.1} px"))
    );
    Ok(e)
}

/// The PID's error on the three paths (30 cm, the tuning seed) with `gains`.
fn pid_point(plan: &Plan, gains: Gains) -> Result<Vec<Option<f64>>, HarnessError> {
    PATHS
        .iter()
        .map(|(path, _)| {
            let name = format!("sweep-{}-{path}", gains.name());
            let patch = cell_patch("pid", path, "30cm", TUNING_SEED, &gains.toml());
            flight(plan, &name, path, &patch)
        })
        .collect()
}

/// Mean over the paths; a failed path counts as infinitely bad.
fn score(errors: &[Option<f64>]) -> f64 {
    errors
        .iter()
        .map(|e| e.unwrap_or(f64::INFINITY))
        .sum::<f64>()
        / errors.len() as f64
}

/// Extensions past the top of a gain's grid while the best sits there.
const MAX_EXTENSIONS: usize = 3;
/// Passes over the gains (a pass that improves nothing ends the sweep).
const MAX_PASSES: usize = 3;

/// The coordinate sweep: each gain in turn over its grid, the others at the best so far; a
/// gain whose best is its grid's largest value is tried ×1.5 further (up to
/// [`MAX_EXTENSIONS`] times), and passes repeat until one improves nothing.
fn sweep_pid(plan: &Plan) -> Result<SweepResult, HarnessError> {
    let mut best = Gains::START;
    let mut points: Vec<(Gains, Vec<Option<f64>>)> = vec![(best, pid_point(plan, best)?)];
    let mut best_score = score(&points[0].1);
    type Set = fn(&mut Gains, f32);
    type Get = fn(&Gains) -> f32;
    let axes: [(&[f32], Set, Get); 4] = [
        (&plan.sweep.kp, |g, v| g.kp = v, |g| g.kp),
        (&plan.sweep.kd, |g, v| g.kd = v, |g| g.kd),
        (&plan.sweep.ki, |g, v| g.ki = v, |g| g.ki),
        (&plan.sweep.kp_area, |g, v| g.kp_area = v, |g| g.kp_area),
    ];
    for _ in 0..MAX_PASSES {
        let before = best;
        for (grid, set, get) in axes {
            let mut values = grid.to_vec();
            for _ in 0..=MAX_EXTENSIONS {
                let base = best;
                for &v in &values {
                    let mut g = base;
                    set(&mut g, v);
                    if points.iter().any(|(p, _)| *p == g) {
                        continue;
                    }
                    let e = pid_point(plan, g)?;
                    let s = score(&e);
                    if s < best_score {
                        best_score = s;
                        best = g;
                    }
                    points.push((g, e));
                }
                let top = points
                    .iter()
                    .map(|(p, _)| get(p))
                    .fold(f32::NEG_INFINITY, f32::max);
                if !(get(&best) == top && top > 0.0) {
                    break;
                }
                values = vec![top * 1.5];
            }
        }
        if best == before {
            break;
        }
    }
    Ok(SweepResult {
        points,
        chosen: best,
    })
}

/// Each effect of the realistic rig off in turn, as a `[sim_world.world]` patch (the first
/// row: none off). All of them together give the ideal rig ([`all_effects_off`]).
pub const EFFECTS_OFF: [(&str, &str); 8] = [
    ("realistic (all effects)", ""),
    (
        "command path off",
        "[sim_world.world.command_path]\nbase_delay_ms = 0.0\njitter_mean_ms = 0.0\n\
         spike_prob = 0.0\nloss_prob = 0.0\nonboard_period_ms = 0.0\ntick_latency_ms = 0.0\n",
    ),
    (
        "camera latency, blur, outliers off",
        "[sim_world.world.tracker]\nextra_latency_ms = 0.0\nlatency_jitter_ms = 0.0\n\
         exposure_ms = 0.0\noutlier_prob = 0.0\n",
    ),
    (
        "tracker noise at the ideal rig's (1 px, 10 %)",
        "[sim_world.world.tracker]\ncentroid_sigma_px = 1.0\narea_rel_sigma = 0.1\n",
    ),
    (
        "Tello loop ideal (no deadband, drift, per-flight spread, heading error)",
        "[sim_world.world.tello_loop]\nquantize_rc = false\ndeadband = 0.0\n\
         drift_mps_per_sqrt_s = 0.0\ncommand_scale_spread = 0.0\ntau_spread = 0.0\n\
         tilt_lag_spread = 0.0\nheading_spread_deg = 0.0\nheading_drift_deg_per_sqrt_s = 0.0\n",
    ),
    (
        "downwash off",
        "[sim_world.world.downwash]\nenabled = false\n",
    ),
    (
        "battery and thrust limit off",
        "[sim_world.world.battery]\nenabled = false\n[sim_world.world.drone]\n\
         thrust_limited = false\n",
    ),
    (
        "wind at the ideal mission's (0.05 m/s)",
        "[sim_world.world]\nwind_sigma_mps = 0.05\n",
    ),
];

/// Every effect of [`EFFECTS_OFF`] switched off by its own key, as one patch: the default
/// mission with it flies as `config/ideal.toml` does.
pub fn all_effects_off() -> String {
    let mut all = toml::Table::new();
    for (_, patch) in &EFFECTS_OFF[1..] {
        if let Ok(t) = patch.parse::<toml::Table>() {
            crate::mission_patch::merge(&mut all, t);
        }
    }
    all.to_string()
}

/// Effects made stronger than the realistic values, to say how large one would have to be
/// to reach the paper's errors (flown with the realistic rig's model, not retrained).
pub const EFFECTS_STRONGER: [(&str, &str); 7] = [
    (
        "camera latency +100 ms (≈ 215 ms end to end)",
        "[sim_world.world.tracker]\nextra_latency_ms = 135.0\n",
    ),
    (
        "camera latency +200 ms (≈ 315 ms end to end)",
        "[sim_world.world.tracker]\nextra_latency_ms = 235.0\n",
    ),
    (
        "Tello loop time constant ×2 (0.6 s)",
        "[sim_world.world.drone]\ntau_v_s = 0.6\n",
    ),
    (
        "Tello loop time constant ×3 (0.9 s)",
        "[sim_world.world.drone]\ntau_v_s = 0.9\n",
    ),
    (
        "tracker noise ×2 (4 px)",
        "[sim_world.world.tracker]\ncentroid_sigma_px = 4.0\n",
    ),
    (
        "planning latency 150 ms (the planner's whole budget)",
        "[sim_world.world.command_path]\ntick_latency_ms = 150.0\n",
    ),
    (
        "command path base delay +100 ms",
        "[sim_world.world.command_path]\nbase_delay_ms = 114.0\n",
    ),
];

/// Runs the whole calibration.
pub fn run(plan: &Plan) -> Result<Report, HarnessError> {
    let data = ensure_data(plan)?;
    let models: Vec<(u64, PathBuf)> = plan
        .model_seeds
        .iter()
        .map(|&s| Ok((s, ensure_model(plan, &data, s)?)))
        .collect::<Result<_, HarnessError>>()?;
    let sweep = sweep_pid(plan)?;
    let mut runs = Vec::new();
    for (path, string, _, _) in PAPER {
        for &fs in &plan.flight_seeds {
            for (ms, model) in &models {
                let name = format!("history-m{ms}-{path}-{string}-s{fs}");
                let extra = format!("[model]\npath = {}\n", toml_path(model));
                let patch = cell_patch("history", path, string, fs, &extra);
                runs.push(Run {
                    controller: "history",
                    path,
                    string,
                    model_seed: *ms,
                    flight_seed: fs,
                    error_px: flight(plan, &name, path, &patch)?,
                });
            }
            let name = format!("pid-{}-{path}-{string}-s{fs}", sweep.chosen.name());
            let patch = cell_patch("pid", path, string, fs, &sweep.chosen.toml());
            runs.push(Run {
                controller: "pid",
                path,
                string,
                model_seed: 0,
                flight_seed: fs,
                error_px: flight(plan, &name, path, &patch)?,
            });
        }
    }
    let (ms, model) = &models[0];
    let fs = plan.flight_seeds[0];
    let mut budget = Vec::new();
    let variants = EFFECTS_OFF.iter().chain(&EFFECTS_STRONGER);
    for (what, off) in variants {
        // Named by the row, so that adding a row never reuses another's flight.
        let slug: String = what
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .collect();
        let name = format!("budget-{slug}-m{ms}-circle-30cm-s{fs}");
        let extra = format!("[model]\npath = {}\n{off}", toml_path(model));
        let patch = cell_patch("history", "circle", "30cm", fs, &extra);
        budget.push(((*what).to_owned(), flight(plan, &name, "circle", &patch)?));
    }
    Ok(Report {
        runs,
        sweep,
        budget,
        seeds: (plan.flight_seeds.len(), plan.model_seeds.len()),
    })
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let sd = if xs.len() > 1 {
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, sd)
}

fn px(e: Option<f64>) -> String {
    e.map_or("failed".into(), |e| format!("{e:.1}"))
}

impl Report {
    /// The cell's errors of `controller` (failed flights left out) and how many failed.
    fn cell(&self, controller: &str, path: &str, string: &str) -> (Vec<f64>, usize) {
        let rs: Vec<&Run> = self
            .runs
            .iter()
            .filter(|r| (r.controller, r.path, r.string) == (controller, path, string))
            .collect();
        let ok: Vec<f64> = rs.iter().filter_map(|r| r.error_px).collect();
        let failed = rs.len() - ok.len();
        (ok, failed)
    }

    /// `results/calibration.md`, its last line the `BENCH` line.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let (nf, nm) = self.seeds;
        let _ = writeln!(s, "# The realistic rig against the paper's real Tello\n");
        let _ = writeln!(
            s,
            "Written by `scripts/calibrate.sh` (`harness::calibrate`). Lockstep flights of the \
             real processes on the default mission's rig (`config/default.toml`, rig = \
             \"realistic\"). MBRL with history (H = 10): {nm} model(s) trained with different \
             `--seed`s, each flown on {nf} flight seed(s); PID: the swept gains below, {nf} \
             flight seed(s). Sim = mean ± sd over flights (failed flights left out and \
             counted); ratio = sim / paper; within = |ratio − 1| ≤ 0.25.\n"
        );
        let _ = writeln!(
            s,
            "| cell | baseline | paper (px) | sim (px) | ratio | within ±25 % |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|");
        let (mut cells, mut within) = (0, 0);
        let mut means: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        for (path, string, hist, pid) in PAPER {
            for (k, (controller, label, paper)) in [
                ("history", "MBRL with history", hist),
                ("pid", "PID (swept)", pid),
            ]
            .into_iter()
            .enumerate()
            {
                let (ok, failed) = self.cell(controller, path, string);
                cells += 1;
                let cell = format!("{path} {string}");
                if ok.is_empty() {
                    let _ = writeln!(
                        s,
                        "| {cell} | {label} | {paper:.1} | all {failed} failed | — | no |"
                    );
                    continue;
                }
                let (m, sd) = mean_sd(&ok);
                means[k].push(m);
                let ratio = m / paper;
                let inside = (ratio - 1.0).abs() <= 0.25;
                within += usize::from(inside);
                let fails = if failed > 0 {
                    format!(" ({failed} failed)")
                } else {
                    String::new()
                };
                let _ = writeln!(
                    s,
                    "| {cell} | {label} | {paper:.1} | {m:.1} ± {sd:.1}{fails} | {ratio:.2} | {} |",
                    if inside { "yes" } else { "no" }
                );
            }
        }
        self.sweep_markdown(&mut s);
        self.budget_markdown(&mut s);
        let avg = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let _ = writeln!(
            s,
            "\nBENCH calibrate cells={cells} within25={within} history_px={:.1} pid_px={:.1}",
            avg(&means[0]),
            avg(&means[1])
        );
        s
    }

    fn sweep_markdown(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## The PID gain sweep\n\nA coordinate sweep (kp, then kd, ki, the area's kp; \
             each over its grid with the others at the best so far, extended ×1.5 past the \
             grid's top while the best sits there, passes repeated until one improves \
             nothing) from the hand-tuned defaults, 30 cm string, flight seed {TUNING_SEED} \
             (never scored); the score is the mean over the three paths (a failed flight \
             scores infinity).\n"
        );
        let _ = writeln!(
            s,
            "| kp (u, v) | ki (u, v) | kd (u, v) | kp (area) | circle | square | figure-8 | mean |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for (g, e) in &self.sweep.points {
            let mark = if *g == self.sweep.chosen {
                " **(chosen)**"
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {:.1}{mark} |",
                g.kp,
                g.ki,
                g.kd,
                g.kp_area,
                px(e[0]),
                px(e[1]),
                px(e[2]),
                score(e)
            );
        }
        let _ = writeln!(
            s,
            "\nChosen gains (`[mpc_planner.pid]`):\n\n```toml\n{}```",
            self.sweep.chosen.toml()
        );
    }

    fn budget_markdown(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## What each effect adds\n\nMBRL with history (the first model), circle 30 cm, \
             the first flight seed, the model trained on the realistic rig; one effect \
             switched off per row, then (below the realistic rig's rows) one effect made \
             stronger than its realistic value, flown with the same model (not retrained: \
             the model's mismatch is part of what it adds).\n"
        );
        let _ = writeln!(s, "| rig | error (px) | vs all effects |");
        let _ = writeln!(s, "|---|---|---|");
        let all = self.budget.first().and_then(|b| b.1);
        for (what, e) in &self.budget {
            let delta = match (e, all) {
                (Some(e), Some(a)) => format!("{:+.1}", e - a),
                _ => "—".into(),
            };
            let _ = writeln!(s, "| {what} | {} | {delta} |", px(*e));
        }
        let paper = PAPER
            .iter()
            .find(|c| (c.0, c.1) == ("circle", "30cm"))
            .map_or(f64::NAN, |c| c.2);
        let nearest = self
            .budget
            .iter()
            .skip(EFFECTS_OFF.len())
            .filter_map(|(what, e)| Some((what, (*e)?)))
            .min_by(|a, b| (a.1 - paper).abs().total_cmp(&(b.1 - paper).abs()));
        if let Some((what, e)) = nearest {
            let _ = writeln!(
                s,
                "\nOf the stronger effects, the one nearest the paper's {paper:.1} px for this \
                 cell: {what}, at {e:.1} px. The realistic rig keeps the plausible values above \
                 (each one's source in its doc comment); no source here supports that one."
            );
        }
    }
}

/// The binaries the calibration's flights depend on: they collect, train and fly.
pub const FLIGHT_BINARIES: [&str; 5] = ["sim_world", "train", "mpc_planner", "logger", "analyze"];

/// A fingerprint of what cached results depend on: the mission's text and the `binaries`
/// in `bin` (FNV-1a, hex). Cached results live under it, so a changed rig or build never
/// reuses them.
pub fn fingerprint(mission: &Path, bin: &Path, binaries: &[&str]) -> Result<String, HarnessError> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for b in bytes {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    feed(&std::fs::read(mission).map_err(|e| err(&mission.display().to_string(), e))?);
    for name in binaries {
        let p = bin.join(name);
        feed(&std::fs::read(&p).map_err(|e| err(&p.display().to_string(), e))?);
    }
    Ok(format!("{h:016x}"))
}

/// The bin directory for experiments: `LF_BIN_DIR`, else the release build.
pub fn release_bin_dir(root: &Path) -> PathBuf {
    std::env::var_os("LF_BIN_DIR").map_or_else(|| root.join("target/release"), PathBuf::from)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn run(
        controller: &'static str,
        path: &'static str,
        string: &'static str,
        e: Option<f64>,
    ) -> Run {
        Run {
            controller,
            path,
            string,
            model_seed: 1,
            flight_seed: 1,
            error_px: e,
        }
    }

    #[test]
    fn the_report_scores_each_cell_against_the_paper_and_ends_with_the_bench_line() {
        let mut runs = Vec::new();
        for (path, string, hist, pid) in PAPER {
            // History at the paper's value in every cell but the circles (half of it);
            // the PID 30 % over it, except one failed flight in the square 18 cm cell.
            let h = if path == "circle" { hist / 2.0 } else { hist };
            runs.push(run("history", path, string, Some(h)));
            runs.push(run("pid", path, string, Some(pid * 1.3)));
        }
        runs.push(run("pid", "square", "18cm", None));
        let report = Report {
            runs,
            sweep: SweepResult {
                points: vec![(Gains::START, vec![Some(1.0), None, Some(3.0)])],
                chosen: Gains::START,
            },
            budget: vec![
                ("realistic (all effects)".into(), Some(10.0)),
                ("x off".into(), Some(8.0)),
            ],
            seeds: (1, 1),
        };
        let md = report.markdown();
        let last = md.lines().last().unwrap();
        let hist_mean = (20.0 + 21.2 + 32.4 + 39.3 + 34.2 + 41.0) / 6.0;
        let pid_mean = 1.3 * (70.6 + 68.0 + 65.8 + 69.5 + 90.2 + 86.4) / 6.0;
        assert_eq!(
            last,
            format!("BENCH calibrate cells=12 within25=4 history_px={hist_mean:.1} pid_px={pid_mean:.1}")
        );
        assert!(
            md.contains("| square 18cm | PID (swept) | 65.8 | 85.5 ± 0.0 (1 failed) | 1.30 | no |"),
            "{md}"
        );
        assert!(md.contains("| x off | 8.0 | -2.0 |"), "{md}");
        assert!(
            md.contains("| failed |"),
            "a failed sweep path is shown: {md}"
        );
    }

    #[test]
    fn gains_become_the_planner_s_pid_table() {
        let t: toml::Table = Gains::START.toml().parse().unwrap();
        let pid = &t["mpc_planner"]["pid"];
        assert_eq!(pid["kp"].as_array().unwrap().len(), 3);
        assert_eq!(pid["kd"][0].as_float(), Some(0.8));
        let patch = cell_patch("pid", "square", "18cm", 4, &Gains::START.toml());
        let t: toml::Table = patch.parse().unwrap();
        assert_eq!(t["mpc_planner"]["path"].as_str(), Some("square"));
        assert_eq!(t["mpc_planner"]["pid"]["ki"][0].as_float(), Some(0.1));
        assert_eq!(
            t["sim_world"]["world"]["drone"]["string_length_m"].as_float(),
            Some(0.18)
        );
        assert_eq!(t["launch"]["seed"].as_integer(), Some(4));
    }
}
