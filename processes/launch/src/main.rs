//! `launch`: flies a mission's process set on a bus prefix of its own and records it into
//! one mcap log (README: "The launcher"). `scripts/launch.sh` builds the workspace and execs this.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::Context;
use clap::{Parser, Subcommand};
use launch::model_prep::ensure_model;
use launch::process_set::{Output, ProcessSet};
use launch::run_plan::{RunPlan, RunRequest};
use launch::supervise::{supervise, End, Event, Supervised, Until};
use runtime::config::ClockMode;

/// Starts the processes of a mission, in order, the logger first (so it sees everything),
/// each in a process group of its own: a terminal's Ctrl-C (or SIGTERM, SIGHUP) reaches the
/// launcher alone, which stops them in the mission's stop order, the logger last. The run
/// ends after its duration, when a process ends (the simulator after its flight) or on a
/// signal; a process that dies is restarted as `[launch] restart` says. Prints `log: PATH`
/// and the log's summary; exits 1 if any process failed, 2 if the run could not start.
#[derive(Debug, Parser)]
#[command(name = "launch")]
struct Cli {
    /// Mission file.
    #[arg(long, global = true, default_value = "config/default.toml")]
    config: PathBuf,
    /// Seconds until the run is stopped, replacing `[launch] duration_s`.
    #[arg(long)]
    duration: Option<f64>,
    /// Every process on the deterministic lockstep clock, replacing `[clock] mode`.
    #[arg(long)]
    lockstep: bool,
    /// The flight's latent label (comma-separated), written into the log's `dataset` record
    /// (replacing the mission's `[dataset] latent`), so the log of a data-collection flight
    /// trains as it is.
    #[arg(long, allow_hyphen_values = true, value_parser = label)]
    label: Option<String>,
    /// The built binaries (default: the launcher's own directory; env LF_BIN_DIR).
    #[arg(long, global = true)]
    bin_dir: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Makes sure the mission's `[model]` exists (trained on first use) and prints its path.
    Model,
}

/// A latent label, checked here and passed on as it was written.
fn label(text: &str) -> Result<String, String> {
    flight_log::dataset_record::parse_latent(text).map(|_| text.to_owned())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match launch_main(&cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("launch: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn launch_main(cli: &Cli) -> anyhow::Result<ExitCode> {
    let bin_dir = match (&cli.bin_dir, std::env::var_os("LF_BIN_DIR")) {
        (Some(d), _) => d.clone(),
        (None, Some(d)) => PathBuf::from(d),
        (None, None) => own_dir().context("finding the launcher's directory")?,
    };
    let request = RunRequest {
        config: cli.config.clone(),
        bin_dir,
        duration_s: cli.duration,
        clock: cli.lockstep.then_some(ClockMode::Lockstep),
    };
    let plan = RunPlan::new(&request)?;
    let model = ensure_model(&plan.mission, &plan.bin_dir)?;
    if let Some(Cmd::Model) = cli.command {
        if let Some(m) = model {
            println!("{}", m.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let shutdown = runtime::Shutdown::install()?;
    std::fs::create_dir_all(&plan.log_dir)
        .with_context(|| format!("creating the log directory {}", plan.log_dir.display()))?;
    let run = plan.begin();
    let extra: Vec<&str> = plan.extra.iter().map(String::as_str).collect();
    let mut set = ProcessSet::new(
        plan.mission.path(),
        &run.prefix,
        &plan.log_dir,
        &plan.bin_dir,
        &extra,
    )
    .with_output(Output::Terminal)
    .with_log_stem(&run.log_stem);
    if let Some(label) = &cli.label {
        set = set.with_logger_args(&["--label", label]);
    }
    set = set.with_terminal(plan.launch.terminal.as_deref());
    eprintln!(
        "launch: run {}: {} (prefix {})",
        run.id,
        plan.launch.processes.join(" "),
        run.prefix
    );
    let until = Until {
        deadline: plan.deadline,
        shutdown,
    };
    let started = std::time::Instant::now();
    let outcome = supervise(&mut set, &plan.launch, &until, &mut show);
    if plan.launch.terminal.is_some() {
        if let Err(e) = launch::terminal::take_back() {
            eprintln!("launch: could not take the terminal back: {e}");
        }
    }
    let outcome = outcome?;
    eprintln!("launch: run took {} s", started.elapsed().as_secs());
    Ok(finish(
        &outcome,
        set.logs.first().map(PathBuf::as_path),
        &plan.bin_dir,
    ))
}

/// Shows what the supervisor does as it happens.
fn show(event: Event<'_>) {
    match event {
        Event::Restarted { name, how, restart } => match restart.args() {
            [] => eprintln!("launch: {name} died ({how}); restarting it"),
            args => eprintln!(
                "launch: {name} died ({how}); restarting it with {}",
                args.join(" ")
            ),
        },
        Event::NoMoreRestarts { name, how } => {
            eprintln!("launch: {name} died again ({how}): no more restarts")
        }
        Event::Stopped(s) if s.clean => {
            println!("launch: stopped {} in {} ms", s.name, s.took.as_millis())
        }
        Event::Stopped(s) => eprintln!(
            "launch: {} did not exit 0 within {} ms of its SIGINT (killed if still running)",
            s.name,
            s.took.as_millis()
        ),
    }
}

/// Reports the run's end and its failures, summarises the log; the exit code.
fn finish(run: &Supervised, log: Option<&Path>, bin_dir: &Path) -> ExitCode {
    match &run.end {
        End::Deadline => eprintln!("launch: the run's duration is over"),
        End::Signal => eprintln!("launch: stopped by a signal"),
        End::Exited { name, how } => eprintln!("launch: {name} ended ({how})"),
    }
    for f in &run.failures {
        eprintln!("launch: failed: {f}");
    }
    let mut failed = !run.clean();
    match log.filter(|l| l.exists()) {
        Some(log) => {
            failed |= !summarise(bin_dir, log);
            println!("log: {}", log.display());
        }
        None => {
            eprintln!("launch: no log was written");
            failed = true;
        }
    }
    ExitCode::from(u8::from(failed))
}

/// `logger info LOG` (to stderr) and `analyze LOG`; whether both succeeded.
fn summarise(bin_dir: &Path, log: &Path) -> bool {
    let info = Command::new(bin_dir.join("logger"))
        .arg("info")
        .arg(log)
        .stdout(std::io::stderr())
        .status()
        .is_ok_and(|s| s.success());
    let analyze = bin_dir.join("analyze");
    let analysed = !analyze.exists()
        || Command::new(analyze)
            .arg(log)
            .status()
            .is_ok_and(|s| s.success());
    info && analysed
}

fn own_dir() -> std::io::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_default())
}
