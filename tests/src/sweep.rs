//! The history sweep (issue 15): where does z help, and by how much. For each rig (ideal,
//! realistic) and history length H ∈ [`HISTORIES`], N models per method (MBRL with history,
//! the latent model) trained with `--history H` on that rig's data of their own seed, each
//! flown on the circle with both trained strings on paired flight seeds: the latent model
//! with z inferred and at its prior mean, MBRL with history. A point is a Table 1 plan
//! ([`crate::table1::run`]) with its own runs file, so the sweep resumes as Table 1 does.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::calibrate::{fingerprint, FLIGHT_BINARIES};
use crate::table1::{self, Cell, Controller, Plan, Run, TRAINED};
use crate::HarnessError;

/// History lengths swept (ticks of past observations and actions in the model's input).
pub const HISTORIES: [usize; 4] = [2, 4, 10, 20];

/// The rigs: name and mission (the world, collection and flights of that rig).
pub const RIGS: [(&str, &str); 2] = [
    ("ideal", "config/ideal.toml"),
    ("realistic", "config/default.toml"),
];

/// The controllers of every point.
pub const CONTROLLERS: [Controller; 3] = [
    Controller::Latent,
    Controller::PriorLatent,
    Controller::History,
];

/// The path flown (the paper's first; the sweep asks about H, not paths).
pub const PATH: &str = "circle";

/// One point of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Point {
    /// [`RIGS`] name.
    pub rig: &'static str,
    /// History length H.
    pub history: usize,
}

impl Point {
    /// Its runs file under `results_dir` (`sweep/<rig>-h<H>.jsonl`).
    pub fn runs_file(&self, results_dir: &Path) -> PathBuf {
        results_dir.join(format!("sweep/{}-h{}.jsonl", self.rig, self.history))
    }
}

/// Every point, in the order flown: H outer, so that an interrupted sweep has both rigs
/// at the lengths it reached.
pub fn points() -> Vec<Point> {
    HISTORIES
        .iter()
        .flat_map(|&history| RIGS.iter().map(move |&(rig, _)| Point { rig, history }))
        .collect()
}

/// What to run.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The workspace (missions are relative to it).
    pub root: PathBuf,
    /// Data, models and flights, per rig fingerprint.
    pub work_dir: PathBuf,
    /// The built binaries.
    pub bin: PathBuf,
    /// Where `sweep/*.jsonl` live (`results/`).
    pub results_dir: PathBuf,
    /// Training seeds.
    pub model_seeds: Vec<u64>,
    /// Flight seeds.
    pub flight_seeds: Vec<u64>,
    /// Flights (and trainings) at a time.
    pub workers: usize,
}

/// The Table 1 plan of `point`: its rig's mission and data (shared by the rig's points),
/// models and flights of its own, every training given `--history H`.
pub fn point_plan(sp: &SweepPlan, point: Point) -> Result<Plan, HarnessError> {
    let (_, mission) = RIGS
        .iter()
        .find(|r| r.0 == point.rig)
        .ok_or_else(|| HarnessError(format!("no rig {}", point.rig)))?;
    let mission = sp.root.join(mission);
    let mut binaries = FLIGHT_BINARIES.to_vec();
    binaries.push("latent_estimator");
    let build = fingerprint(&mission, &sp.bin, &binaries)?;
    let rig_dir = sp.work_dir.join(&build);
    Ok(Plan {
        mission,
        work_dir: rig_dir.join(format!("h{}", point.history)),
        data_dir: rig_dir.join("data"),
        bin: sp.bin.clone(),
        runs_file: point.runs_file(&sp.results_dir),
        controllers: CONTROLLERS.to_vec(),
        train_args: vec!["--history".into(), point.history.to_string()],
        model_seeds: sp.model_seeds.clone(),
        flight_seeds: sp.flight_seeds.clone(),
        cells: TRAINED
            .iter()
            .map(|&string| Cell { path: PATH, string })
            .collect(),
        pid_gains: String::new(),
        workers: sp.workers,
        build,
    })
}

/// Flies every point's missing flights in [`points`]' order; returns each point's runs.
/// Stops between points (and, inside one, after the flights under way) once `stop` is set.
pub fn run(sp: &SweepPlan, stop: &AtomicBool) -> Result<Vec<(Point, Vec<Run>)>, HarnessError> {
    std::fs::create_dir_all(&sp.work_dir)
        .map_err(|e| HarnessError(format!("{}: {e}", sp.work_dir.display())))?;
    let mut out = Vec::new();
    for point in points() {
        if stop.load(Ordering::SeqCst) {
            return Err(HarnessError(
                "interrupted between the sweep's points".into(),
            ));
        }
        eprintln!("sweep: {} rig, H = {}", point.rig, point.history);
        let plan = point_plan(sp, point)?;
        out.push((point, table1::run(&plan, stop)?));
    }
    Ok(out)
}

/// Every point's runs as its file holds them (points without a file left out).
pub fn read(results_dir: &Path) -> Result<Vec<(Point, Vec<Run>)>, HarnessError> {
    let mut out = Vec::new();
    for point in points() {
        let runs = table1::read_runs(&point.runs_file(results_dir))?;
        if !runs.is_empty() {
            out.push((point, runs));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn every_rig_and_history_is_a_point_with_its_own_runs_file() {
        let ps = points();
        assert_eq!(ps.len(), HISTORIES.len() * RIGS.len());
        let mut files: Vec<PathBuf> = ps.iter().map(|p| p.runs_file(Path::new("r"))).collect();
        files.sort();
        files.dedup();
        assert_eq!(files.len(), ps.len());
        assert_eq!(ps[0].history, HISTORIES[0], "H outer");
        assert_eq!(ps[1].history, HISTORIES[0]);
    }

    #[test]
    fn a_point_trains_with_its_history_and_shares_its_rigs_data() {
        let root = crate::workspace_root();
        let tmp = crate::TempDir::new("sweep_plan").unwrap();
        let bin = tmp.path().to_path_buf();
        let mut names = FLIGHT_BINARIES.to_vec();
        names.push("latent_estimator");
        for name in names {
            std::fs::write(bin.join(name), name).unwrap();
        }
        let sp = SweepPlan {
            root,
            work_dir: "/w".into(),
            bin: bin.clone(),
            results_dir: "/r".into(),
            model_seeds: vec![1, 2, 3],
            flight_seeds: vec![1],
            workers: 2,
        };
        let a = point_plan(&sp, points()[0]).unwrap();
        let b = point_plan(&sp, points()[2]).unwrap();
        let c = point_plan(&sp, points()[1]).unwrap();
        assert_eq!(a.train_args, ["--history", "2"]);
        assert_eq!(b.train_args, ["--history", "4"]);
        assert_eq!(a.data_dir, b.data_dir, "one rig's points share its data");
        assert_ne!(a.work_dir, b.work_dir, "models of their own");
        assert_ne!(a.data_dir, c.data_dir, "rigs apart");
        // Three models × one seed × two strings × three controllers.
        assert_eq!(table1::jobs(&a).len(), 3 * 2 * 3);
    }
}
