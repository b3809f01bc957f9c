//! `mpc_planner`: the planner process ([`mpc_planner::PlannerNode`] on the bus).

use std::process::ExitCode;

use clap::Parser;
use mpc_planner::{PlannerConfig, PlannerNode};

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
        let mut cfg = PlannerConfig::from_mission(&ctx.mission)?;
        cfg.rejoin = cli.rejoin;
        let mut node = PlannerNode::new(cfg, ctx.seed, &ctx.clock)?;
        runtime::drive(&mut node, &ctx)?;
        Ok(ExitCode::SUCCESS)
    })
}
