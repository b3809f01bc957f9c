//! Table 1 on the realistic rig with paired statistics (`harness::table1`):
//! `scripts/table1.sh [--quick] [--report]`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::calibrate;
use harness::table1::{self, Plan};

/// Trains the models, flies every controller on every cell and seed, writes the report.
#[derive(Debug, Parser)]
struct Cli {
    /// One model per method, one flight seed, the trained strings only (≈ 15 min on 2
    /// cores); its own runs file and report.
    #[arg(long)]
    quick: bool,
    /// Only recompute the report from the runs file.
    #[arg(long)]
    report: bool,
    /// Models per method (training seeds 1..=N); default 3, 1 with --quick.
    #[arg(long)]
    models: Option<u64>,
    /// Flight seeds (1..=N); default 5, 1 with --quick.
    #[arg(long)]
    seeds: Option<u64>,
    /// Flights at a time.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// The mission whose rig flies.
    #[arg(long, default_value = "config/default.toml")]
    config: PathBuf,
    /// Data, models and flights (per build).
    #[arg(long, default_value = "target/table1")]
    work_dir: PathBuf,
    /// The PID's gains: the report of `scripts/calibrate.sh`.
    #[arg(long, default_value = "results/calibration.md")]
    calibration: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let root = harness::workspace_root();
    let name = if cli.quick { "table1-quick" } else { "table1" };
    let runs_file = root.join(format!("results/{name}/runs.jsonl"));
    let out = root.join(format!("results/{name}.md"));
    if !cli.report {
        let plan = plan(&cli, &root, runs_file.clone())?;
        let stop = harness::interrupt::stop_on_ctrl_c("table1")
            .context("installing the Ctrl-C handler")?;
        table1::run(&plan, stop)?;
    }
    let runs = table1::read_runs(&runs_file)?;
    anyhow::ensure!(!runs.is_empty(), "{}: no flights", runs_file.display());
    let text = harness::table1_report::markdown(&runs);
    std::fs::write(&out, &text).with_context(|| format!("writing {}", out.display()))?;
    print!("{text}");
    Ok(())
}

fn plan(cli: &Cli, root: &std::path::Path, runs_file: PathBuf) -> anyhow::Result<Plan> {
    let n =
        |v: Option<u64>, full: u64| (1..=v.unwrap_or(if cli.quick { 1 } else { full })).collect();
    let mission = cli
        .config
        .canonicalize()
        .with_context(|| format!("mission {}", cli.config.display()))?;
    let bin = calibrate::release_bin_dir(root);
    let mut binaries = calibrate::FLIGHT_BINARIES.to_vec();
    binaries.push("latent_estimator");
    let build = calibrate::fingerprint(&mission, &bin, &binaries)?;
    let work = cli.work_dir.join(&build);
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let work = work.canonicalize()?;
    eprintln!("table1: work directory {}", work.display());
    let md = std::fs::read_to_string(&cli.calibration)
        .with_context(|| format!("the PID's gains: {}", cli.calibration.display()))?;
    let pid_gains = table1::chosen_pid_gains(&md).with_context(|| {
        format!(
            "{}: no \"Chosen gains\" TOML block (scripts/calibrate.sh writes it)",
            cli.calibration.display()
        )
    })?;
    Ok(Plan {
        mission,
        data_dir: work.join("data"),
        work_dir: work,
        bin,
        runs_file,
        controllers: table1::CONTROLLERS.to_vec(),
        train_args: Vec::new(),
        model_seeds: n(cli.models, 3),
        flight_seeds: n(cli.seeds, 5),
        cells: table1::cells(!cli.quick),
        pid_gains,
        workers: cli.workers,
        build,
    })
}
