//! Pickup → carry → dropoff on the realistic rig (`harness::pickup`):
//! `scripts/pickup.sh --rig realistic [--report]`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::pickup::{self, PickupPlan};
use harness::{calibrate, pickup_report, runs_file};

/// Trains the models, flies every controller on every model and flight seed, writes the
/// report.
#[derive(Debug, Parser)]
struct Cli {
    /// Only recompute the report from the runs file.
    #[arg(long)]
    report: bool,
    /// Models per method (training seeds 1..=N).
    #[arg(long, default_value_t = 3)]
    models: u64,
    /// Flight seeds (1..=N).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Flights (and trainings) at a time.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Data, models and flights (per build).
    #[arg(long, default_value = "target/pickup")]
    work_dir: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let root = harness::workspace_root();
    let results = root.join("results");
    let runs_path = results.join("pickup-realistic/runs.jsonl");
    if !cli.report {
        let plan = PickupPlan {
            root: root.clone(),
            work_dir: std::path::absolute(&cli.work_dir)
                .with_context(|| format!("work directory {}", cli.work_dir.display()))?,
            bin: calibrate::release_bin_dir(&root),
            runs_file: runs_path.clone(),
            model_seeds: (1..=cli.models).collect(),
            flight_seeds: (1..=cli.seeds).collect(),
            workers: cli.workers,
        };
        let stop = harness::interrupt::stop_on_ctrl_c("pickup")
            .context("installing the Ctrl-C handler")?;
        pickup::run(&plan, stop)?;
    }
    let runs: Vec<pickup::PickupRun> = runs_file::read(&runs_path)?;
    anyhow::ensure!(!runs.is_empty(), "{}: no flights", runs_path.display());
    let text = pickup_report::markdown(&runs);
    let md = results.join("pickup-realistic.md");
    std::fs::write(&md, &text).with_context(|| format!("writing {}", md.display()))?;
    print!("{text}");
    println!("{}", pickup_report::bench(&runs));
    Ok(())
}
