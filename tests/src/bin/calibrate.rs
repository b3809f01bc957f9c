//! Calibrates the realistic rig against the paper (`harness::calibrate`):
//! `scripts/calibrate.sh [--quick]`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::calibrate::{self, Plan, Sweep};

/// Flies MBRL with history and a swept PID on Table 1's cells and compares with the paper.
#[derive(Debug, Parser)]
struct Cli {
    /// One model and one flight seed, a coarse PID sweep.
    #[arg(long)]
    quick: bool,
    /// The mission whose rig is calibrated.
    #[arg(long, default_value = "config/default.toml")]
    config: PathBuf,
    /// Data, models, flights and their analyses (a rerun reuses them).
    #[arg(long, default_value = "target/calibrate")]
    work_dir: PathBuf,
    /// The report.
    #[arg(long, default_value = "results/calibration.md")]
    out: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let root = harness::workspace_root();
    let (seeds, sweep, work) = if cli.quick {
        (vec![1], Sweep::quick(), cli.work_dir.join("quick"))
    } else {
        (vec![1, 2, 3], Sweep::full(), cli.work_dir.join("full"))
    };
    let mission = cli
        .config
        .canonicalize()
        .with_context(|| format!("mission {}", cli.config.display()))?;
    let bin = calibrate::release_bin_dir(&root);
    // Flights are reused only by a rerun of the same mission on the same binaries.
    let work = work.join(calibrate::fingerprint(
        &mission,
        &bin,
        &calibrate::FLIGHT_BINARIES,
    )?);
    // Absolute: the flights' missions live elsewhere and name the models by path.
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let work = work.canonicalize()?;
    eprintln!("calibrate: work directory {}", work.display());
    let plan = Plan {
        mission,
        work_dir: work,
        bin,
        flight_seeds: seeds.clone(),
        model_seeds: seeds,
        sweep,
    };
    let report = calibrate::run(&plan)?;
    let text = report.markdown();
    std::fs::write(&cli.out, &text).with_context(|| format!("writing {}", cli.out.display()))?;
    print!("{text}");
    Ok(())
}
