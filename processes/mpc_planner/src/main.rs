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
    /// The drone is already flying the path (a restart by a supervisor): join the path at
    /// the waypoint nearest the payload instead of flying it back to the path's start.
    #[arg(long)]
    rejoin: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("mpc_planner")?;
        let mut cfg = run::PlannerConfig::from_mission(&ctx.mission)?;
        cfg.rejoin = cli.rejoin;
        run::run(&cfg, &ctx)
    })
}
