//! `bus_probe`: publishes every topic of the table at its nominal rate for a while, then
//! prints how many messages it sent per topic. It stands in for the pipeline when testing
//! the logger and the launch script.

use std::process::ExitCode;

use bus_probe::run;
use clap::Parser;

#[derive(Debug, Parser)]
#[command(about = "Publish synthetic messages on every latent-flight topic")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
    /// Seconds to publish, replacing `[bus_probe] duration_s`.
    #[arg(long)]
    duration_s: Option<f64>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let (mission, bus_cfg) = cli.process.load()?;
        let mut cfg: run::ProbeConfig = mission.section("bus_probe")?;
        if let Some(d) = cli.duration_s {
            cfg.duration_s = d;
        }
        if !(cfg.duration_s >= 0.0 && cfg.duration_s.is_finite()) {
            anyhow::bail!(mission.invalid("bus_probe.duration_s", "must be >= 0 seconds"));
        }
        let shutdown = runtime::Shutdown::install()?;
        let bus = runtime::Bus::open(&bus_cfg, "bus_probe")?;
        run::run(&cfg, &bus, &shutdown)
    })
}
