//! `teleop`: keys from the terminal (or a pipe) to [`teleop::TeleopNode`] on the bus.

use std::io::Read;
use std::process::ExitCode;

use clap::Parser;
use teleop::keys::KeyDecoder;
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

/// Reads stdin until it ends, sending each key with its arrival time.
fn read_keys(keys: crossbeam_channel::Sender<(teleop::keys::Key, u64)>) {
    let mut stdin = std::io::stdin().lock();
    let mut decoder = KeyDecoder::default();
    let mut buf = [0u8; 64];
    while let Ok(n) = stdin.read(&mut buf) {
        if n == 0 {
            break; // the keys ended; the dead-man rule stops the drone
        }
        let now = runtime::monotonic_ns();
        decoder.feed(&buf[..n], |k| {
            let _ = keys.send((k, now));
        });
    }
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
        // Not joined: it blocks in read until the process ends.
        std::thread::spawn(move || read_keys(tx));
        let mut node = TeleopNode::new(&cfg, rx, ctx.shutdown.clone());
        runtime::drive(&mut node, &ctx)?;
        drop(raw);
        Ok(ExitCode::SUCCESS)
    })
}
