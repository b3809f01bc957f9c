//! What each effect of the realistic rig leaves for the latent to infer
//! (`harness::latent_information`): `scripts/latent_information.sh`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::calibrate;
use harness::latent_information::{self, Plan};

/// Collects, trains and measures the latent's evidence on every rig variant.
#[derive(Debug, Parser)]
struct Cli {
    /// The realistic mission.
    #[arg(long, default_value = "config/default.toml")]
    config: PathBuf,
    /// Data, models and measurements (a rerun reuses them).
    #[arg(long, default_value = "target/latent_information")]
    work_dir: PathBuf,
    /// Variants measured at once.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// The report.
    #[arg(long, default_value = "results/latent_information.md")]
    out: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let root = harness::workspace_root();
    let mission = cli
        .config
        .canonicalize()
        .with_context(|| format!("mission {}", cli.config.display()))?;
    let bin = calibrate::release_bin_dir(&root);
    // The variants depend on what collects, trains and measures.
    let binaries = ["sim_world", "train", "inference_sweep"];
    let work = cli
        .work_dir
        .join(calibrate::fingerprint(&mission, &bin, &binaries)?);
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let plan = Plan {
        mission: mission.clone(),
        work_dir: work.canonicalize()?,
        bin,
        workers: cli.workers,
    };
    let measured = latent_information::run(&plan)?;
    let text = latent_information::markdown(&measured, &cli.config);
    std::fs::write(&cli.out, &text).with_context(|| format!("writing {}", cli.out.display()))?;
    print!("{text}");
    Ok(())
}
