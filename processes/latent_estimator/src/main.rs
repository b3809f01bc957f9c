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
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("latent_estimator")?;
        let cfg = run::EstimatorConfig::from_mission(&ctx.mission)?;
        run::run(&cfg, &ctx)
    })
}
