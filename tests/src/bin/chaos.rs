//! Flies the chaos run (`harness::chaos`) and checks its invariants: `scripts/chaos.sh`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::{chaos, chaos_check, faults};

/// Flies the real-drone path under seeded random faults and checks the invariants.
#[derive(Debug, Parser)]
struct Cli {
    /// Mission of the real-drone path.
    #[arg(long, default_value = "config/sim_rig.toml")]
    config: PathBuf,
    /// Seconds to fly in all (sorties of at most 450 s).
    #[arg(long, default_value_t = 120.0)]
    seconds: f64,
    /// Seed of the fault schedule (sortie i uses seed + i).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Directory for each sortie's mission, logs and stderr (kept for inspection).
    #[arg(long, default_value = "target/chaos")]
    work_dir: PathBuf,
    /// Markdown file for the report.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> anyhow::Result<std::process::ExitCode> {
    let cli = Cli::parse();
    anyhow::ensure!(
        cli.seconds >= chaos::WARMUP_S + chaos::QUIET_END_S + 5.0,
        "--seconds {}: a sortie needs at least {} s (warm-up, a fault, the quiet end)",
        cli.seconds,
        chaos::WARMUP_S + chaos::QUIET_END_S + 5.0
    );
    let mission = cli
        .config
        .canonicalize()
        .with_context(|| format!("mission {}", cli.config.display()))?;
    let plan = chaos::ChaosPlan {
        mission,
        seconds: cli.seconds,
        seed: cli.seed,
        work_dir: cli.work_dir.clone(),
        bin: faults::default_bin_dir(),
    };
    let sorties = chaos::run(&plan)?;
    let verdict = chaos_check::check(&sorties);
    let command = format!(
        "scripts/chaos.sh --seconds {} --seed {}",
        cli.seconds, cli.seed
    );
    let report = chaos_check::markdown(&verdict, &command);
    print!("{report}");
    if let Some(out) = &cli.out {
        std::fs::write(out, &report).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(if verdict.violations.is_empty() {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    })
}
