//! `tello_link`: the link process ([`tello_link::LinkMachine`] in its UDP shell).

use std::process::ExitCode;

use clap::Parser;
use tello_link::{LinkConfig, Start};

#[derive(Debug, Parser)]
#[command(about = "DJI Tello link for latent-flight")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
    /// Restarted by a supervisor (the launcher) after the link died: take over an airborne
    /// drone, never take off; a drone on the ground is left there, one that sends no state
    /// is told to land, and the link exits.
    #[arg(long)]
    take_over: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("tello_link")?;
        let cfg = LinkConfig::from_mission(&ctx.mission)?;
        let start = if cli.take_over {
            Start::TakeOver
        } else {
            Start::Mission
        };
        tello_link::run(&cfg, start, &ctx)
    })
}
