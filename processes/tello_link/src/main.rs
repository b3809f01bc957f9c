//! `tello_link`: the Tello SDK client as a process. Handshake (with retries), battery check,
//! take-off; then every `VelocityCommand` becomes `rc` (scaled by config, re-sent at a steady
//! rate), state packets become `DroneTelemetry`, and the drone-side failsafes run here: hover
//! (`rc 0 0 0 0`) once a command's deadline passes, land after a configured silence, land on
//! shutdown. Prints its counters on exit.

use std::process::ExitCode;

use clap::Parser;

mod config;
mod run;
mod telemetry;

#[derive(Debug, Parser)]
#[command(about = "DJI Tello link for latent-flight")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
    /// Restarted by a supervisor (launch.sh) after the link died: take over an airborne
    /// drone, never take off; a drone on the ground is left there, one that sends no state
    /// is told to land, and the link exits.
    #[arg(long)]
    take_over: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("tello_link")?;
        let cfg = config::LinkConfig::from_mission(&ctx.mission)?;
        let start = if cli.take_over {
            run::Start::TakeOver
        } else {
            run::Start::Mission
        };
        run::run(&cfg, start, &ctx)
    })
}
