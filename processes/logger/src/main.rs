//! `logger`: records every topic of the run into one mcap file. `logger info FILE` prints a
//! log's channels, message counts and time span.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use logger::run;

#[derive(Debug, Parser)]
#[command(about = "Record every latent-flight topic into an mcap file")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    process: runtime::ProcessArgs,
    /// Log file to create (default: `[logger] dir` / run-<time>-<prefix>.mcap).
    #[arg(long)]
    output: Option<PathBuf>,
    /// The flight's latent label (comma-separated), written into the log's `dataset` record
    /// (replacing the mission's `[dataset] latent`): the log is then a dataset.
    #[arg(long, allow_hyphen_values = true, value_parser = flight_log::dataset_record::parse_latent)]
    label: Option<Latent>,
}

/// A latent label, one argument however many numbers (an alias: clap's derive would take
/// `Option<Vec<f32>>` as a list of arguments).
type Latent = Vec<f32>;

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a log's channels, message counts per channel and time span.
    Info {
        /// The .mcap file.
        file: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| match &cli.command {
        Some(Command::Info { file }) => info(file),
        None => start(&cli),
    })
}

fn info(file: &std::path::Path) -> anyhow::Result<ExitCode> {
    let summary = flight_log::read_log(file, |_| {})?;
    print!("{summary}");
    Ok(ExitCode::SUCCESS)
}

fn start(cli: &Cli) -> anyhow::Result<ExitCode> {
    let (mission, bus_cfg) = cli.process.load()?;
    let mut cfg = run::LoggerConfig::from_mission(&mission)?;
    cfg.dataset = logger::dataset_section::dataset_record(&mission, cli.label.as_deref())?;
    let shutdown = runtime::Shutdown::install()?;
    let bus = runtime::Bus::open(&bus_cfg, "logger")
        .with_context(|| format!("opening the bus with prefix {:?}", bus_cfg.prefix))?;
    // Its own lines go into the log like every process's (at once: it starts first, and
    // what it says before the end is recorded only while it records).
    let now = std::time::Duration::ZERO;
    if let Err(e) = runtime::log_forward::start_forwarding(&bus_cfg, "logger", now) {
        tracing::warn!("log lines stay on stderr only: {e}");
    }
    // On a host that follows the run's clock, its wall clock is the leader's once the tunnel
    // (started after the logger) has measured it, so that both hosts' logs line up.
    if mission.clock()?.follows_tunnel() {
        runtime::clock_follow::start_following(&bus_cfg, "logger", None)?;
    }
    let output = match &cli.output {
        Some(p) => p.clone(),
        None => cfg.dir.join(format!(
            "run-{}-{}.mcap",
            runtime::realtime_ns() / 1_000_000_000,
            bus_cfg.prefix.trim_end_matches('_')
        )),
    };
    let clock_mode = cli.process.clock.unwrap_or(mission.clock()?.mode);
    let code = run::run(&cfg, &mission, &bus, &shutdown, &output, clock_mode)?;
    drop(bus);
    // Its forwarding node closes first (what it says from here on goes to stderr only).
    runtime::log_forward::stop_forwarding();
    runtime::clock_follow::stop_following();
    // The logger is the last process of a run to stop: leave no iceoryx2 file behind.
    match runtime::close_domain(&bus_cfg) {
        Ok(runtime::DomainClose::Closed { .. }) => {}
        Ok(runtime::DomainClose::InUse(alive)) => {
            tracing::info!(?alive, "other processes still on the bus; domain left open")
        }
        Err(e) => tracing::warn!("closing the bus domain: {e}"),
    }
    Ok(code)
}
