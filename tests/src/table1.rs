//! Table 1 on the realistic rig with paired statistics (issue 15): every controller flown on
//! circle / square / figure-8 × the trained strings (and, in the full run, an unseen
//! string), in lockstep through the real processes.
//!
//! - Models: for each training seed S, data collected on the mission's rig with seed S and
//!   every method trained on it with `--seed S`; the methods of one seed share their data.
//! - Flights: each controller on each cell and flight seed; the flight seed is the world's
//!   (wind, drift, tracker noise, command path: `sim::NoiseStreams`), so the controllers of
//!   a cell and seed meet the same disturbances (paired).
//! - Scoring: two laps, the second scored (the first holds the approach and the latent's
//!   convergence; Table 1 reports settled tracking).
//! - Every flight is appended to `runs.jsonl` as it lands; a rerun flies only what is
//!   missing, and [`crate::table1_report`] computes the tables from that file alone.

use std::path::{Path, PathBuf};
use std::process::Command;

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use crate::calibrate::run_tool;
use crate::flight::fly_lockstep;
use crate::mission_patch::toml_path;
use crate::{runs_file, HarnessError};

/// A controller of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Controller {
    /// The latent model, z inferred online by the latent estimator.
    Latent,
    /// The latent model given the true z.
    KnownLatent,
    /// The latent model with z at the prior mean, no inference: whether inferring z matters.
    PriorLatent,
    /// MBRL with history (H = 10), no latent.
    History,
    /// MBRL without history.
    NoHistory,
    /// The PID with the gains `scripts/calibrate.sh` swept.
    Pid,
    /// The context-encoder model (PEARL / CaDM style), z encoded from the task's
    /// transitions by the estimator (`method = "encoder"`).
    Encoder,
}

/// Every controller, in the table's order.
pub const CONTROLLERS: [Controller; 7] = [
    Controller::Latent,
    Controller::KnownLatent,
    Controller::PriorLatent,
    Controller::Encoder,
    Controller::History,
    Controller::NoHistory,
    Controller::Pid,
];

impl Controller {
    /// The name in `runs.jsonl`.
    pub fn name(self) -> &'static str {
        match self {
            Controller::Latent => "latent",
            Controller::KnownLatent => "known_latent",
            Controller::PriorLatent => "prior_latent",
            Controller::History => "history",
            Controller::NoHistory => "no_history",
            Controller::Pid => "pid",
            Controller::Encoder => "encoder",
        }
    }

    /// The row label.
    pub fn label(self) -> &'static str {
        match self {
            Controller::Latent => "inferred latent",
            Controller::KnownLatent => "known latent",
            Controller::PriorLatent => "latent at the prior mean",
            Controller::History => "MBRL with history",
            Controller::NoHistory => "MBRL without history",
            Controller::Pid => "PID (swept)",
            Controller::Encoder => "context encoder",
        }
    }

    /// The controller named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        CONTROLLERS.into_iter().find(|c| c.name() == name)
    }

    /// The trained model it flies, if any.
    pub fn method(self) -> Option<Method> {
        match self {
            Controller::Latent | Controller::KnownLatent | Controller::PriorLatent => {
                Some(Method::Latent)
            }
            Controller::History => Some(Method::History),
            Controller::NoHistory => Some(Method::NoHistory),
            Controller::Encoder => Some(Method::Encoder),
            Controller::Pid => None,
        }
    }

    /// Whether it flies with the latent estimator.
    fn estimates(self) -> bool {
        matches!(self, Controller::Latent | Controller::Encoder)
    }
}

/// A trained model kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Structured 1-D latent (string length), H = 10.
    Latent,
    /// No latent, H = 10.
    History,
    /// No latent, no history.
    NoHistory,
    /// Unstructured 1-D latent given by a context encoder, H = 10.
    Encoder,
}

/// Every method.
pub const METHODS: [Method; 4] = [
    Method::Latent,
    Method::History,
    Method::NoHistory,
    Method::Encoder,
];

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Latent => "latent",
            Method::History => "history",
            Method::NoHistory => "no_history",
            Method::Encoder => "encoder",
        }
    }

    fn train_args(self) -> &'static [&'static str] {
        match self {
            Method::Latent => &[],
            Method::History => &["--latent", "none"],
            Method::NoHistory => &["--latent", "none", "--history", "0"],
            Method::Encoder => &["--latent", "encoder"],
        }
    }
}

/// A string of the table: name, length (m), the latent label the simulator reports as the
/// truth (linear in the length: 18 cm → −1, 30 cm → +1).
pub type StringCase = (&'static str, f64, f32);

/// The strings the models are trained on.
pub const TRAINED: [StringCase; 2] = [("18cm", 0.18, -1.0), ("30cm", 0.30, 1.0)];

/// A string never trained on, beyond the trained range (label 2 by the same line).
pub const UNSEEN: StringCase = ("36cm", 0.36, 2.0);

/// The paths and their waypoints (one a tick).
pub const PATHS: [(&str, usize); 3] = [("circle", 50), ("square", 56), ("figure8", 80)];

/// Seconds allowed for the approach to the first waypoint.
pub const APPROACH_S: f64 = 8.0;

/// Laps flown; the last is scored.
pub const LAPS: usize = 2;

/// Seconds of a flight of `path`: the approach and [`LAPS`] laps at one waypoint a tick.
pub fn flight_s(path: &str) -> f64 {
    let points = PATHS.iter().find(|p| p.0 == path).map_or(50, |p| p.1);
    APPROACH_S + (LAPS * points) as f64 * 0.25 + 0.5
}

/// One cell: a path and a string.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Path name.
    pub path: &'static str,
    /// The string.
    pub string: StringCase,
}

/// The cells of a run: every path × the trained strings, and with `unseen` every path ×
/// [`UNSEEN`].
pub fn cells(unseen: bool) -> Vec<Cell> {
    let mut strings = TRAINED.to_vec();
    if unseen {
        strings.push(UNSEEN);
    }
    strings
        .iter()
        .flat_map(|&string| PATHS.iter().map(move |&(path, _)| Cell { path, string }))
        .collect()
}

/// One flight as `runs.jsonl` keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// [`Controller::name`].
    pub controller: String,
    /// Path name.
    pub path: String,
    /// String name.
    pub string: String,
    /// Training seed of the model (0: the PID, no model).
    pub model_seed: u64,
    /// Flight seed (the world's noise streams).
    pub flight_seed: u64,
    /// Mean pixel error of the scored (last) lap; `None` when the flight failed.
    pub error_px: Option<f64>,
    /// Mean pixel error of every lap.
    pub lap_error_px: Vec<Option<f64>>,
    /// Why the flight failed (empty: it did not).
    pub failures: Vec<String>,
    /// Seconds until the latent estimate first came within 0.25 of the truth.
    pub latent_first_within_s: Option<f64>,
    /// Seconds until it stayed within 0.25.
    pub latent_converged_s: Option<f64>,
    /// The last estimate and the truth.
    pub latent_final: Option<f64>,
    /// The true latent.
    pub latent_truth: Option<f64>,
    /// Plan time p50, ms.
    pub plan_ms_p50: Option<f64>,
    /// Lockstep deadlines a process missed (waited out [`crate::flight::LOCKSTEP_TIMEOUT_S`]
    /// for an input and went on): such a flight is not the deterministic one.
    #[serde(default)]
    pub missed_deadlines: u64,
    /// The build that flew it ([`crate::calibrate::fingerprint`]).
    pub build: String,
}

impl Run {
    /// The key a rerun looks a flight up by.
    pub fn key(&self) -> (String, String, String, u64, u64) {
        (
            self.controller.clone(),
            self.path.clone(),
            self.string.clone(),
            self.model_seed,
            self.flight_seed,
        )
    }

    /// The record of a flight from its `analyze --json`: the scored lap is the last of
    /// [`LAPS`]; a flight that did not fly them all fails.
    pub fn from_analysis(job: &Job, a: &serde_json::Value, build: &str) -> Self {
        let laps: Vec<Option<f64>> = a["lap_error_px"]
            .as_array()
            .map(|l| l.iter().map(serde_json::Value::as_f64).collect())
            .unwrap_or_default();
        let mut failures: Vec<String> = a["failures"]
            .as_array()
            .map(|f| {
                f.iter()
                    .filter_map(|x| x.as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default();
        let completed = a["laps_completed"].as_u64().unwrap_or(0);
        if completed < LAPS as u64 && failures.is_empty() {
            failures.push(format!("{completed} of {LAPS} laps flown"));
        }
        let error_px = laps
            .get(LAPS - 1)
            .copied()
            .flatten()
            .filter(|_| failures.is_empty());
        Self {
            controller: job.controller.name().into(),
            path: job.cell.path.into(),
            string: job.cell.string.0.into(),
            model_seed: job.model_seed,
            flight_seed: job.flight_seed,
            error_px,
            lap_error_px: laps,
            failures,
            latent_first_within_s: a["latent_first_within_s"].as_f64(),
            latent_converged_s: a["latent_converged_s"].as_f64(),
            latent_final: a["latent_final"].as_f64(),
            latent_truth: a["latent_truth"].as_f64(),
            plan_ms_p50: a["plan_ms_p50"].as_f64(),
            missed_deadlines: a["missed_deadlines"].as_u64().unwrap_or(0),
            build: build.into(),
        }
    }
}

/// One flight to fly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    /// The controller.
    pub controller: Controller,
    /// The cell.
    pub cell: Cell,
    /// Training seed (0 for the PID).
    pub model_seed: u64,
    /// Flight seed.
    pub flight_seed: u64,
}

impl Job {
    fn key(&self) -> (String, String, String, u64, u64) {
        (
            self.controller.name().into(),
            self.cell.path.into(),
            self.cell.string.0.into(),
            self.model_seed,
            self.flight_seed,
        )
    }

    fn slug(&self) -> String {
        format!(
            "{}-{}-{}-m{}-s{}",
            self.controller.name(),
            self.cell.path,
            self.cell.string.0,
            self.model_seed,
            self.flight_seed
        )
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The mission whose rig flies (`config/default.toml`).
    pub mission: PathBuf,
    /// Models and flights of this build.
    pub work_dir: PathBuf,
    /// The datasets (one per training seed and string; plans of one rig share them).
    pub data_dir: PathBuf,
    /// The built binaries.
    pub bin: PathBuf,
    /// Where every flight is appended.
    pub runs_file: PathBuf,
    /// The controllers flown, in the table's order ([`CONTROLLERS`] for Table 1).
    pub controllers: Vec<Controller>,
    /// Arguments every training gets after its method's (the sweep's `--history N`).
    pub train_args: Vec<String>,
    /// Training seeds.
    pub model_seeds: Vec<u64>,
    /// Flight seeds.
    pub flight_seeds: Vec<u64>,
    /// The cells.
    pub cells: Vec<Cell>,
    /// The PID's `[mpc_planner.pid]` table.
    pub pid_gains: String,
    /// Flights at a time.
    pub workers: usize,
    /// The build's fingerprint, recorded with every flight.
    pub build: String,
}

/// Every flight of `plan`, in order: model seed, flight seed, cell, controller (the PID
/// once per flight seed).
pub fn jobs(plan: &Plan) -> Vec<Job> {
    let mut jobs = Vec::new();
    for (i, &model_seed) in plan.model_seeds.iter().enumerate() {
        for &flight_seed in &plan.flight_seeds {
            for &cell in &plan.cells {
                for &controller in &plan.controllers {
                    let model_seed = match controller.method() {
                        Some(_) => model_seed,
                        None if i == 0 => 0,
                        None => continue,
                    };
                    jobs.push(Job {
                        controller,
                        cell,
                        model_seed,
                        flight_seed,
                    });
                }
            }
        }
    }
    jobs
}

/// The mission patch that flies `job` with the model at `model`.
pub fn patch(plan: &Plan, job: &Job, model: Option<&Path>) -> String {
    let (_, length, label) = job.cell.string;
    let c = job.controller;
    let processes = if c.estimates() {
        r#"["logger", "latent_estimator", "mpc_planner", "sim_world"]"#
    } else {
        r#"["logger", "mpc_planner", "sim_world"]"#
    };
    let planner = match c {
        Controller::Latent
        | Controller::PriorLatent
        | Controller::KnownLatent
        | Controller::Encoder => "latent",
        Controller::History => "history",
        Controller::NoHistory => "no_history",
        Controller::Pid => "pid",
    };
    let (planner, known) = match c {
        Controller::KnownLatent => ("known_latent", format!("known_latent = [{label:?}]\n")),
        Controller::PriorLatent => ("known_latent", "known_latent = [0.0]\n".to_owned()),
        _ => (planner, String::new()),
    };
    let mut s = format!(
        "[launch]\nprocesses = {processes}\nseed = {}\n\n[sim_world.world]\nlatent = [{label:?}]\n\n\
         [sim_world.world.drone]\nstring_length_m = {length:?}\n\n[mpc_planner]\n\
         controller = \"{planner}\"\npath = \"{}\"\n{known}",
        job.flight_seed, job.cell.path
    );
    if let Some(m) = model {
        s += &format!("\n[model]\npath = {}\n\n[latent_estimator]\n", toml_path(m));
        if c == Controller::Encoder {
            s += "method = \"encoder\"\n";
        }
    }
    if c == Controller::Pid {
        s += &format!("\n{}", plan.pid_gains);
    }
    s
}

fn err(what: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{what}: {e}"))
}

/// The datasets of training seed `seed` (18 and 30 cm), collected once.
fn ensure_data(plan: &Plan, seed: u64) -> Result<[PathBuf; 2], HarnessError> {
    let data = &plan.data_dir;
    let sets = ["18", "30"].map(|cm| data.join(format!("collect-{cm}cm-seed{seed}.mcap")));
    if !sets.iter().all(|p| p.exists()) {
        eprintln!("table1: collecting data, seed {seed}");
        run_tool(
            Command::new(plan.bin.join("sim_world"))
                .arg("--config")
                .arg(&plan.mission)
                .args(["collect", "--force", "--quiet", "--seed", &seed.to_string()])
                .arg("--out-dir")
                .arg(data),
            "sim_world collect",
        )?;
    }
    Ok(sets)
}

fn model_path(plan: &Plan, method: Method, seed: u64) -> PathBuf {
    plan.work_dir
        .join(format!("models/{}-seed{seed}.safetensors", method.name()))
}

/// The model of `method` and training seed `seed`, trained once on that seed's data.
fn ensure_model(plan: &Plan, method: Method, seed: u64) -> Result<PathBuf, HarnessError> {
    let path = model_path(plan, method, seed);
    if path.exists() {
        return Ok(path);
    }
    let sets = ensure_data(plan, seed)?;
    eprintln!("table1: training {} seed {seed}", method.name());
    // Written aside and renamed, so an interrupted training never leaves a model behind.
    let partial = path.with_extension("partial.safetensors");
    run_tool(
        Command::new(plan.bin.join("train"))
            .args(method.train_args())
            .args(&plan.train_args)
            .args(["--quiet", "--seed", &seed.to_string()])
            .arg("--data")
            .arg(&sets[0])
            .arg("--data")
            .arg(&sets[1])
            .arg("--out")
            .arg(&partial),
        "train",
    )?;
    std::fs::rename(&partial, &path).map_err(|e| err(&path.display().to_string(), e))?;
    Ok(path)
}

/// The flights a `runs.jsonl` holds.
pub fn read_runs(path: &Path) -> Result<Vec<Run>, HarnessError> {
    runs_file::read(path)
}

fn fly(plan: &Plan, job: &Job) -> Result<Run, HarnessError> {
    let model = job
        .controller
        .method()
        .map(|m| model_path(plan, m, job.model_seed));
    let patch = patch(plan, job, model.as_deref());
    let dir = plan.work_dir.join("flights").join(job.slug());
    let flown = fly_lockstep(
        &plan.mission,
        &patch,
        flight_s(job.cell.path),
        &dir,
        &plan.bin,
    )?;
    Ok(Run::from_analysis(job, &flown.analysis, &plan.build))
}

/// Trains what is missing, then flies every job `runs_file` lacks, `plan.workers` at a
/// time, appending each as it lands (a file of another build is moved aside first).
/// Returns every run of the file.
pub fn run(plan: &Plan, stop: &AtomicBool) -> Result<Vec<Run>, HarnessError> {
    let mut done =
        runs_file::read_of_build(&plan.runs_file, &plan.build, |r: &Run| &r.build, "table1")?;
    let todo: Vec<Job> = jobs(plan)
        .into_iter()
        .filter(|j| !done.iter().any(|r| r.key() == j.key()))
        .collect();
    eprintln!(
        "table1: {} flights recorded for this build, {} to fly",
        done.len(),
        todo.len()
    );
    // Data first, seed by seed (the methods of a seed share it), then the models, one per
    // worker at a time (training is single-threaded).
    for &seed in &plan.model_seeds {
        ensure_data(plan, seed)?;
    }
    let methods: Vec<Method> = METHODS
        .into_iter()
        .filter(|m| plan.controllers.iter().any(|c| c.method() == Some(*m)))
        .collect();
    let trainings: Vec<(Method, u64)> = plan
        .model_seeds
        .iter()
        .flat_map(|&s| methods.iter().map(move |&m| (m, s)))
        .collect();
    pool(
        plan.workers,
        stop,
        &trainings,
        |&(m, s)| ensure_model(plan, m, s),
        |_| Ok(()),
    )?;
    if let Some(dir) = plan.runs_file.parent() {
        std::fs::create_dir_all(dir).map_err(|e| err(&dir.display().to_string(), e))?;
    }
    let total = todo.len();
    let mut landed = 0;
    pool(
        plan.workers,
        stop,
        &todo,
        |j| fly(plan, j),
        |run: Run| {
            runs_file::append(&plan.runs_file, &run)?;
            landed += 1;
            eprintln!(
                "table1: [{landed}/{total}] {} {} {} m{} s{}: {}",
                run.controller,
                run.path,
                run.string,
                run.model_seed,
                run.flight_seed,
                run.error_px.map_or_else(
                    || format!("failed ({})", run.failures.join(", ")),
                    |e| format!("{e:.1} px")
                )
            );
            done.push(run);
            Ok(())
        },
    )?;
    Ok(done)
}

/// Runs `work` on every item, `workers` at a time (crossbeam channel as the queue), and
/// hands each result to `land` on this thread as it arrives. Once `stop` is set (Ctrl-C) or
/// an error comes, no new item starts; the work under way finishes and lands. Returns the
/// first error.
pub(crate) fn pool<T: Sync, R: Send>(
    workers: usize,
    stop: &AtomicBool,
    items: &[T],
    work: impl Fn(&T) -> Result<R, HarnessError> + Sync,
    mut land: impl FnMut(R) -> Result<(), HarnessError>,
) -> Result<(), HarnessError> {
    let (jobs, queue) = crossbeam_channel::unbounded();
    for item in items {
        let _ = jobs.send(item);
    }
    drop(jobs);
    let (done, finished) = crossbeam_channel::unbounded();
    let failed = AtomicBool::new(false);
    let mut first_error = None;
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            let (queue, done, work, failed) = (queue.clone(), done.clone(), &work, &failed);
            s.spawn(move || {
                for item in queue.iter() {
                    if stop.load(Ordering::SeqCst) || failed.load(Ordering::SeqCst) {
                        break;
                    }
                    let _ = done.send(work(item));
                }
            });
        }
        drop(done);
        for r in finished.iter() {
            if let Err(e) = r.and_then(&mut land) {
                failed.store(true, Ordering::SeqCst);
                first_error.get_or_insert(e);
            }
        }
    });
    first_error.map_or(Ok(()), Err)
}

/// The `[mpc_planner.pid]` table `scripts/calibrate.sh` chose, read from its report (the
/// fenced TOML after "Chosen gains").
pub fn chosen_pid_gains(calibration_md: &str) -> Option<String> {
    let after = calibration_md.split("Chosen gains").nth(1)?;
    let body = after.split("```toml\n").nth(1)?.split("```").next()?;
    let t: toml::Table = body.parse().ok()?;
    t.get("mpc_planner")?.get("pid")?;
    Some(body.to_owned())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn plan() -> Plan {
        Plan {
            mission: "m.toml".into(),
            work_dir: "/w".into(),
            data_dir: "/w/data".into(),
            bin: "/b".into(),
            runs_file: "/r/runs.jsonl".into(),
            controllers: CONTROLLERS.to_vec(),
            train_args: Vec::new(),
            model_seeds: vec![1, 2, 3],
            flight_seeds: vec![1, 2],
            cells: cells(true),
            pid_gains: "[mpc_planner.pid]\nkp = [8.0, 8.0, 400.0]\n".into(),
            workers: 2,
            build: "b".into(),
        }
    }

    #[test]
    fn every_model_flies_every_cell_and_seed_and_the_pid_once_per_seed() {
        let p = plan();
        let jobs = jobs(&p);
        let per_model = CONTROLLERS.len() - 1;
        assert_eq!(jobs.len(), 9 * 2 * (3 * per_model + 1));
        let pid = jobs
            .iter()
            .filter(|j| j.controller == Controller::Pid)
            .count();
        assert_eq!(pid, 9 * 2);
        let mut keys: Vec<_> = jobs.iter().map(Job::key).collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), jobs.len(), "no flight twice");
    }

    #[test]
    fn the_patch_flies_the_controller_on_its_cell() {
        let p = plan();
        let cell = Cell {
            path: "square",
            string: UNSEEN,
        };
        let job = |controller| Job {
            controller,
            cell,
            model_seed: 2,
            flight_seed: 5,
        };
        let prior: toml::Table = patch(&p, &job(Controller::PriorLatent), Some(Path::new("/m")))
            .parse()
            .unwrap();
        assert_eq!(
            prior["mpc_planner"]["controller"].as_str(),
            Some("known_latent")
        );
        assert_eq!(
            prior["mpc_planner"]["known_latent"][0].as_float(),
            Some(0.0)
        );
        assert_eq!(prior["launch"]["seed"].as_integer(), Some(5));
        assert_eq!(
            prior["sim_world"]["world"]["latent"][0].as_float(),
            Some(2.0)
        );
        let n = prior["launch"]["processes"].as_array().unwrap().len();
        assert_eq!(n, 3, "no estimator without inference");
        let known: toml::Table = patch(&p, &job(Controller::KnownLatent), Some(Path::new("/m")))
            .parse()
            .unwrap();
        assert_eq!(
            known["mpc_planner"]["known_latent"][0].as_float(),
            Some(2.0)
        );
        let latent: toml::Table = patch(&p, &job(Controller::Latent), Some(Path::new("/m")))
            .parse()
            .unwrap();
        assert_eq!(latent["launch"]["processes"].as_array().unwrap().len(), 4);
        assert_eq!(latent["model"]["path"].as_str(), Some("/m"));
        let enc: toml::Table = patch(&p, &job(Controller::Encoder), Some(Path::new("/e")))
            .parse()
            .unwrap();
        assert_eq!(enc["latent_estimator"]["method"].as_str(), Some("encoder"));
        assert_eq!(enc["mpc_planner"]["controller"].as_str(), Some("latent"));
        assert_eq!(enc["launch"]["processes"].as_array().unwrap().len(), 4);
        let pid: toml::Table = patch(&p, &job(Controller::Pid), None).parse().unwrap();
        assert_eq!(pid["mpc_planner"]["pid"]["kp"][0].as_float(), Some(8.0));
        assert!(pid.get("model").is_none());
    }

    #[test]
    fn the_last_lap_is_scored_and_a_flight_short_of_it_fails() {
        let job = Job {
            controller: Controller::History,
            cell: cells(false)[0],
            model_seed: 1,
            flight_seed: 1,
        };
        let a: serde_json::Value = serde_json::from_str(
            r#"{"lap_error_px":[20.0,12.5,30.0],"laps_completed":2,"failures":[],
                "latent_first_within_s":null,"latent_converged_s":null,"latent_final":null,
                "latent_truth":null,"plan_ms_p50":100.0}"#,
        )
        .unwrap();
        let r = Run::from_analysis(&job, &a, "b");
        assert_eq!(r.error_px, Some(12.5));
        assert!(r.failures.is_empty());
        let short: serde_json::Value = serde_json::from_str(
            r#"{"lap_error_px":[20.0,12.5],"laps_completed":1,"failures":[]}"#,
        )
        .unwrap();
        let r = Run::from_analysis(&job, &short, "b");
        assert_eq!(r.error_px, None);
        assert_eq!(r.failures, vec!["1 of 2 laps flown".to_owned()]);
    }

    #[test]
    fn the_pid_gains_come_from_the_calibration_report() {
        let md = "x\n\nChosen gains (`[mpc_planner.pid]`):\n\n```toml\n[mpc_planner.pid]\n\
                  kp = [8.0, 8.0, 400.0]\n```\n";
        let g = chosen_pid_gains(md).unwrap();
        assert!(g.contains("kp = [8.0, 8.0, 400.0]"));
        assert_eq!(chosen_pid_gains("no gains here"), None);
    }
}
