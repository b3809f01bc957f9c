//! `preflight`: the checklist of a mission ([`preflight::check`]).

use std::process::ExitCode;

use clap::Parser;

/// Checks everything a real flight of the mission needs and prints a checklist; exits 0 only
/// when every item passed (1 if one failed, 2 if the mission is invalid).
#[derive(Debug, Parser)]
#[command(about = "Check a mission's rig before flying it")]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let (mission, bus) = cli.process.load()?;
        println!("preflight: {}", mission.path().display());
        let list = preflight::check(&mission, &bus)?;
        print!("{list}");
        Ok(if list.passed() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        })
    })
}
