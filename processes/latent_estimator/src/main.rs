//! `latent_estimator`: the estimator process ([`latent_estimator::EstimatorNode`] on the bus).

use std::process::ExitCode;

use clap::Parser;
use latent_estimator::{Estimator, EstimatorConfig, EstimatorNode, ESTIMATOR_NICE};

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
        let cfg = EstimatorConfig::from_mission(&ctx.mission)?;
        if let Err(e) = runtime::lower_priority(ESTIMATOR_NICE) {
            tracing::warn!("could not lower the estimator's priority: {e}");
        }
        let mut node = EstimatorNode::new(Estimator::new(cfg, ctx.seed)?);
        runtime::drive(&mut node, &ctx)?;
        Ok(ExitCode::SUCCESS)
    })
}
