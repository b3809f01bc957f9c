//! The base-station benchmark (`scripts/base_station.sh`): a flight split across two hosts
//! on one machine (`harness::split_run`: network namespaces, a veth pair, the base
//! station's clock 7 s ahead), the default planner and estimator on the base station; the
//! observation → command latency with and without the hop, what the hop adds, and the
//! missed deadlines. Its last line is
//! `BENCH base_station p50_ms=<f> p99_ms=<f> hop_p99_ms=<f> missed=<n>`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::split_run::{fly, latencies, missed_by, quantile, read, SplitPlan};

/// Flies the split run and measures it.
#[derive(Debug, Parser)]
struct Cli {
    /// The drone side's flight, s.
    #[arg(long, default_value_t = 40.0)]
    duration: f64,
    /// Directory for the missions, logs and outputs.
    #[arg(long, default_value = "target/base_station")]
    work_dir: PathBuf,
    /// Markdown file for the table.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The PID planner alone on the base station (no estimator, no CEM): what the hop is
    /// without the planner's load on the cores.
    #[arg(long)]
    pid: bool,
}

/// The base station's patch for `--pid`.
const PID: &str = "[launch]\nprocesses = [\"logger\", \"tunnel\", \"mpc_planner\"]\n\n\
                   [mpc_planner]\ncontroller = \"pid\"\n";

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if !(cli.duration.is_finite() && cli.duration >= 10.0) {
        anyhow::bail!("--duration {}: at least 10 s", cli.duration);
    }
    std::fs::create_dir_all(&cli.work_dir)
        .with_context(|| format!("creating {}", cli.work_dir.display()))?;
    let plan = SplitPlan {
        bin_dir: harness::faults::default_bin_dir(),
        dir: cli.work_dir.canonicalize()?,
        duration_s: cli.duration,
        clock_offset_s: 7,
        drone_patch: String::new(),
        base_patch: if cli.pid { PID.into() } else { String::new() },
        events: Vec::new(),
        prefixes: (
            harness::unique_prefix("bs_drone"),
            harness::unique_prefix("bs_base"),
        ),
    };
    let planner = if cli.pid {
        "the PID planner"
    } else {
        "the latent planner and estimator"
    };
    eprintln!(
        "base_station: a {:.0} s flight split across two network namespaces, {planner} on the base station",
        cli.duration
    );
    let run = fly(&plan).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (drone, base) = (read(&run.drone_log), read(&run.base_log));
    let (drone, base) = (
        drone.map_err(|e| anyhow::anyhow!("{e}"))?,
        base.map_err(|e| anyhow::anyhow!("{e}"))?,
    );
    let ticks = latencies(&drone, &base);
    let total: Vec<f64> = ticks.iter().map(|t| t.total_ms).collect();
    let hop: Vec<f64> = ticks.iter().map(|t| t.hop_ms).collect();
    let local: Vec<f64> = ticks.iter().map(|t| t.total_ms - t.hop_ms).collect();
    let missed = missed_by(&drone, u64::MAX);
    let offset = base
        .offsets
        .last()
        .map_or(f64::NAN, |o| o.offset_ns as f64 * 1e-9);
    let row = |name: &str, v: &[f64]| {
        format!(
            "| {name} | {:.2} | {:.2} | {:.2} |",
            quantile(v, 0.5),
            quantile(v, 0.99),
            quantile(v, 1.0)
        )
    };
    let table = [
        format!("{planner} on the base station; {} ticks; the base station's clock measured {offset:+.4} s from the drone side's (set: -7 s); {missed} missed deadlines\n", ticks.len()),
        "| observation → command, ms | p50 | p99 | max |".into(),
        "|---|---|---|---|".into(),
        row("across the hop (drone side to base station and back)", &total),
        row("without the hop (the tick's wait and the planning)", &local),
        row("the hop (the observation's way out, the command's way back)", &hop),
    ]
    .join("\n");
    println!("{table}\n");
    if let Some(out) = &cli.out {
        let text = format!(
            "# The base station: a flight split across two hosts\n\n`scripts/base_station.sh --duration {:.0}{}`: the drone side and the base station \
             each in a network namespace of its own on one machine, joined by a veth pair (the base station's clock 7 s ahead); {planner} on the base \
             station. Every tick from the first command on, the start's seconds of frequent discovery included.\n\n{table}\n\n\
             Logs: `{}` (drone side), `{}` (base station).\n",
            cli.duration,
            if cli.pid { " --pid" } else { "" },
            run.drone_log.display(),
            run.base_log.display()
        );
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    }
    println!(
        "BENCH base_station p50_ms={:.2} p99_ms={:.2} hop_p99_ms={:.2} missed={missed}",
        quantile(&total, 0.5),
        quantile(&total, 0.99),
        quantile(&hop, 0.99)
    );
    Ok(())
}
