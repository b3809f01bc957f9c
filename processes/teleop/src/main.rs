//! `teleop`: keys from the terminal (or a pipe) to [`teleop::TeleopNode`] on the bus.

use std::process::ExitCode;

use clap::Parser;
use teleop::input::{read_keys, read_pad};
use teleop::terminal::RawMode;
use teleop::{TeleopConfig, TeleopNode};

#[derive(Debug, Parser)]
#[command(
    about = "Fly the drone by keyboard: a/d left/right, w/s forward/back, r/f up/down \
             (arrows too), space stop, q quit"
)]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let ctx = cli.process.start("teleop")?;
        let cfg = TeleopConfig::from_mission(&ctx.mission)?;
        let raw = RawMode::enter()?;
        if raw.active() {
            eprintln!(
                "teleop: a/d left/right, w/s forward/back, r/f up/down (arrows too), space \
                 stop, q quit"
            );
        }
        let (tx, rx) = crossbeam_channel::unbounded();
        let pad = cfg.pad();
        if let Some(p) = pad.clone() {
            let tx = tx.clone();
            // Not joined: it blocks in read until the process ends.
            std::thread::spawn(move || read_pad(&p, &tx));
        }
        std::thread::spawn(move || read_keys(std::io::stdin().lock(), &tx));
        let mut node = TeleopNode::new(&cfg, pad, rx, ctx.shutdown.clone());
        runtime::drive(&mut node, &ctx)?;
        drop(raw);
        Ok(ExitCode::SUCCESS)
    })
}
