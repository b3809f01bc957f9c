//! `explorer`: the data-collection explorer ([`explorer::ExplorerNode`] on the bus).

use std::process::ExitCode;

use clap::Parser;
use explorer::{ExplorerConfig, ExplorerNode};

#[derive(Debug, Parser)]
#[command(about = "Smoothed random exploration within safety bounds, for collecting data")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("explorer")?;
        let cfg = ExplorerConfig::from_mission(&ctx.mission)?;
        let mut node = ExplorerNode::new(&cfg, ctx.seed, &ctx.clock);
        runtime::drive(&mut node, &ctx)?;
        Ok(ExitCode::SUCCESS)
    })
}
