//! `latent_estimator`: forms transitions (o_k, a_k, o_{k+1}) from the observations and the
//! commands of each tick, keeps those since the last task change (`TaskEvent`), runs online
//! inference of the latent posterior through the frozen model and publishes
//! `LatentEstimate{k}` every tick. Lockstep: a fixed number of inference steps per tick.

use std::process::ExitCode;

use clap::Parser;

mod run;

#[derive(Debug, Parser)]
#[command(about = "Online latent inference for latent-flight")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    runtime::init_logging();
    let cli = Cli::parse();
    let result = (|| -> anyhow::Result<ExitCode> {
        let (mission, bus_cfg) = cli.process.load()?;
        let cfg = run::EstimatorConfig::from_mission(&mission)?;
        let clock = mission.clock()?;
        let seed = mission.launch()?.seed;
        let shutdown = runtime::Shutdown::install()?;
        let bus = runtime::Bus::open(&bus_cfg, "latent_estimator")?;
        run::run(&cfg, &clock, seed, &bus, &shutdown)
    })();
    result.unwrap_or_else(|e| {
        tracing::error!("{e:#}");
        ExitCode::FAILURE
    })
}
