//! The model's item: the mission's `[model]` loads in the planner and in the estimator as
//! the mission configures them (the processes' own constructors, so whatever would stop
//! them at start stops this), and both fly the same file.

use latent_estimator::{Estimator, EstimatorConfig};
use mpc_planner::{PlannerConfig, PlannerNode};
use runtime::config::MissionFile;

use crate::checklist::Check;

const MODEL: &str = "model loads and matches";

/// The model's item for `mission`, whose process set is `processes`.
pub fn check_model(mission: &MissionFile, processes: &[String], seed: u64) -> Check {
    let has = |p: &str| processes.iter().any(|q| q == p);
    let (planner, estimator) = (has("mpc_planner"), has("latent_estimator"));
    if !planner && !estimator {
        return Check::not_needed(MODEL, "neither a planner nor an estimator flies");
    }
    match load(mission, planner, estimator, seed) {
        Ok(seen) => Check::pass(MODEL, seen),
        Err(e) => Check::fail(MODEL, format!("{e:#}")),
    }
}

/// What loaded, or why it did not.
fn load(
    mission: &MissionFile,
    planner: bool,
    estimator: bool,
    seed: u64,
) -> anyhow::Result<String> {
    let clock = mission.clock()?;
    let planner_hash = if planner {
        let cfg = PlannerConfig::from_mission(mission)?;
        let kind = cfg.controller;
        let node = PlannerNode::new(cfg, seed, &clock)?;
        match node.model_hash() {
            None => return Ok(format!("the planner flies {kind:?}, without a model")),
            h => h,
        }
    } else {
        None
    };
    let estimator_hash = if estimator {
        let cfg = EstimatorConfig::from_mission(mission)?;
        Some(Estimator::new(cfg, seed)?.model_hash())
    } else {
        None
    };
    let path = mission.model()?.path;
    match (planner_hash, estimator_hash) {
        (Some(p), Some(e)) if p != e => anyhow::bail!(
            "the planner loaded {p:016x} and the estimator {e:016x} from {}: the file changed \
             between them (a training writing it?)",
            path.display()
        ),
        (p, e) => Ok(format!(
            "{} ({:016x}) loads in {}",
            path.display(),
            p.or(e).unwrap_or(0),
            match (planner, estimator) {
                (true, true) => "the planner and the estimator",
                (true, false) => "the planner",
                _ => "the estimator",
            }
        )),
    }
}
