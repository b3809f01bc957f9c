//! `watchdog`: liveness supervision of the process set. It hears every process's Health
//! heartbeat and SIGKILLs one that has been silent past its bound (`[watchdog]`), so that
//! the launcher's restart policy applies to a hung process as to a dead one.

use std::process::ExitCode;

use clap::Parser;
use watchdog::{liveness, run};

#[derive(Debug, Parser)]
#[command(about = "Kill latent-flight processes whose heartbeat stopped")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("watchdog")?;
        let cfg: liveness::WatchdogConfig = ctx.mission.section_or_default("watchdog")?;
        if let Err((key, why)) = cfg.check() {
            anyhow::bail!(ctx.mission.invalid(&format!("watchdog.{key}"), why));
        }
        run::run(&cfg, &ctx)
    })
}
