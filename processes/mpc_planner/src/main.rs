//! `mpc_planner`: each tick, the latest observation (and, for the `latent` controller, the
//! tick's latent estimate) goes through the configured controller; the command is published
//! with its diagnostics and the waypoints. Lockstep: waits for observation k and estimate k,
//! answers command k.

use std::process::ExitCode;

use clap::Parser;

mod run;

#[derive(Debug, Parser)]
#[command(about = "Model-predictive planner of latent-flight")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    runtime::init_logging();
    let cli = Cli::parse();
    let result = (|| -> anyhow::Result<ExitCode> {
        let (mission, bus_cfg) = cli.process.load()?;
        let cfg = run::PlannerConfig::from_mission(&mission)?;
        let clock = mission.clock()?;
        let seed = mission.launch()?.seed;
        let shutdown = runtime::Shutdown::install()?;
        let bus = runtime::Bus::open(&bus_cfg, "mpc_planner")?;
        run::run(&cfg, &clock, seed, &bus, &shutdown)
    })();
    result.unwrap_or_else(|e| {
        tracing::error!("{e:#}");
        ExitCode::FAILURE
    })
}
