//! `analyze`: post-flight figures of one or more logs — tracking error against the waypoints,
//! latent estimate against the truth and its convergence time, missed deadlines, plan times.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

mod flight;

#[derive(Debug, Parser)]
#[command(about = "Analyse latent-flight logs")]
struct Cli {
    /// Log files.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        for log in &cli.logs {
            let s = flight::FlightSummary::from_log(log)?;
            println!("{}:", log.display());
            print!("{s}");
        }
        Ok(ExitCode::SUCCESS)
    })
}
