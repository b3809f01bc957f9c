//! `tello_emulator`: a Tello on loopback for tests and the simulated "link" mode. Prints
//! `listening on ADDR` once ready (with `--listen 127.0.0.1:0` the port is chosen freely),
//! serves until SIGINT/SIGTERM, then prints its counters.

use std::net::SocketAddr;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use sim::{EmulatorConfig, Faults, TelloEmulator};

#[derive(Debug, Parser)]
#[command(about = "Emulate a DJI Tello (SDK text protocol over UDP) backed by the simulator")]
struct Cli {
    /// Address to receive commands on (the real drone's port; tests use 127.0.0.1:0).
    #[arg(long, default_value = "127.0.0.1:8889")]
    listen: SocketAddr,
    /// Where to send state packets (default: the commanding client's address, port 8890).
    #[arg(long)]
    state_to: Option<SocketAddr>,
    /// Percentage of datagrams lost, each direction.
    #[arg(long, default_value_t = 0.0)]
    loss_pct: f64,
    /// Delay added to every sent datagram, in milliseconds.
    #[arg(long, default_value_t = 0)]
    delay_ms: u64,
    /// Percentage of sent datagrams duplicated.
    #[arg(long, default_value_t = 0.0)]
    duplicate_pct: f64,
    /// Percentage of sent datagrams reordered (overtaken by the next one).
    #[arg(long, default_value_t = 0.0)]
    reorder_pct: f64,
    /// Seconds without a command before a flying drone lands by itself.
    #[arg(long, default_value_t = tello_protocol::AUTO_LAND_S)]
    auto_land_s: f64,
    /// String length of the simulated payload.
    #[arg(long)]
    string_length_m: Option<f64>,
    /// Seed of the fault and physics noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| run(cli))
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    if !(cli.auto_land_s.is_finite() && cli.auto_land_s > 0.0) {
        anyhow::bail!(
            "--auto-land-s {}: must be a positive number of seconds",
            cli.auto_land_s
        );
    }
    let mut cfg = EmulatorConfig::new(cli.listen);
    cfg.state_to = cli.state_to;
    cfg.seed = cli.seed;
    cfg.auto_land = Duration::from_secs_f64(cli.auto_land_s);
    cfg.faults = Faults {
        loss_pct: cli.loss_pct,
        delay: Duration::from_millis(cli.delay_ms),
        duplicate_pct: cli.duplicate_pct,
        reorder_pct: cli.reorder_pct,
        silent: false,
    };
    if let Some(l) = cli.string_length_m {
        cfg.world.drone.string_length_m = l;
    }
    let shutdown = runtime::Shutdown::install()?;
    let mut emulator = TelloEmulator::bind(cfg).context("starting the emulator")?;
    println!("listening on {}", emulator.local_addr()?);
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !shutdown.requested() {
                std::thread::sleep(Duration::from_millis(20));
            }
            stop.store(true, Ordering::SeqCst);
        })
    };
    let stats = emulator.run(&stop);
    let _ = watcher.join();
    println!("{stats:?}");
    Ok(ExitCode::SUCCESS)
}
