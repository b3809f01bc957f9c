//! Runs the soak (`harness::soak`) and writes its table: `scripts/soak.sh`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::soak::{self, SoakPlan};

/// Flies the default process set for a long time under CPU contention.
#[derive(Debug, Parser)]
struct Cli {
    /// Total minutes: half one real-time flight, half lockstep flights back to back.
    #[arg(long, default_value_t = 30.0)]
    minutes: f64,
    /// The mission.
    #[arg(long, default_value = "config/default.toml")]
    config: PathBuf,
    /// Simulated seconds of each lockstep flight.
    #[arg(long, default_value_t = 60.0)]
    lockstep_flight_s: f64,
    /// No CPU hog.
    #[arg(long)]
    no_hog: bool,
    /// Directory for the flights' missions, logs and stderr.
    #[arg(long, default_value = "target/soak")]
    work_dir: PathBuf,
    /// Markdown file for the table.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if !(cli.minutes.is_finite() && cli.minutes > 0.0) {
        anyhow::bail!("--minutes {}: must be a positive number", cli.minutes);
    }
    let half_s = cli.minutes * 30.0;
    let plan = SoakPlan {
        mission: cli
            .config
            .canonicalize()
            .with_context(|| format!("mission {}", cli.config.display()))?,
        patch: String::new(),
        realtime_s: half_s,
        lockstep_s: half_s,
        lockstep_flight_s: cli.lockstep_flight_s,
        hog: !cli.no_hog,
        work_dir: cli.work_dir,
        bin: harness::faults::default_bin_dir(),
    };
    eprintln!(
        "soak: {half_s:.0} s real time, then {half_s:.0} s of {:.0}-s lockstep flights{}",
        plan.lockstep_flight_s,
        if plan.hog {
            ", a CPU hog on core 0"
        } else {
            ""
        }
    );
    let reports = soak::run(&plan)?;
    let table = soak::table(&reports);
    println!("{table}");
    if let Some(out) = cli.out {
        std::fs::write(&out, &table).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}
