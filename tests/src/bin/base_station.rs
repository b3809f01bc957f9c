//! The base-station benchmark (`scripts/base_station.sh`): a flight split across two hosts
//! on one machine (`harness::split_run`: network namespaces, a veth pair, the base
//! station's clock 7 s ahead), the default planner and estimator on the base station; the
//! observation → command latency with and without the hop, what the hop adds, the tunnels'
//! own round trip (their clock probes), this machine's wake-up latency beside it, and the
//! missed deadlines. Its last line is
//! `BENCH base_station p50_ms=<f> p99_ms=<f> hop_p99_ms=<f> missed=<n>`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use harness::split_run::{fly, latencies, missed_by, quantile, read, SplitPlan, TickLatency};
use harness::wake_latency::WakeSampler;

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
    /// CSV of every tick's latencies (when it arrived, s from the first; total, out, back, ms).
    #[arg(long)]
    ticks: Option<PathBuf>,
}

/// The base station's patch for `--pid`.
const PID: &str = "[launch]\nprocesses = [\"logger\", \"tunnel\", \"mpc_planner\"]\n\n\
                   [mpc_planner]\ncontroller = \"pid\"\n";

/// The base station's clock probes, s: each a round trip through both tunnels and nothing
/// else, 20 a second for a distribution (the default, 0.5 s, gives 80 in a flight).
const PROBE_PERIOD_S: f64 = 0.05;

/// The wake-up sampler's sleep.
const WAKE_PERIOD: Duration = Duration::from_millis(2);

/// What the run measured, ms.
struct Measured {
    ticks: Vec<TickLatency>,
    rtt: Vec<f64>,
    wake: Vec<f64>,
    missed: u64,
    offset_s: f64,
}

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
        probe_period_s: Some(PROBE_PERIOD_S),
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
    let wake = WakeSampler::start(WAKE_PERIOD);
    let run = fly(&plan).map_err(|e| anyhow::anyhow!("{e}"));
    let wake = wake.stop();
    let run = run?;
    let m = measure(&run, wake)?;
    if let Some(path) = &cli.ticks {
        write_ticks(path, &m.ticks)?;
    }
    let table = table(&m, planner);
    println!("{table}\n");
    if let Some(out) = &cli.out {
        let text = format!(
            "# The base station: a flight split across two hosts\n\n`scripts/base_station.sh --duration {:.0}{}`: the drone side and the base station \
             each in a network namespace of its own on one machine, joined straight by a veth pair (the base station's clock 7 s ahead); {planner} on the \
             base station; its tunnel probing the drone side's clock every {PROBE_PERIOD_S} s. Every tick from the first command on.\n\n{table}\n\n\
             The hop per tick is taken between the two loggers' receive times, so each logger's own wake-up is in it; the tunnels' round trip is what \
             their clock probes took through both tunnels and back, no other process on the way. The last row is a thread of the benchmark sleeping \
             {} ms again and again during the flight: how late this machine wakes a thread, which every crossing does several times.\n\n\
             Logs: `{}` (drone side), `{}` (base station).\n",
            cli.duration,
            if cli.pid { " --pid" } else { "" },
            WAKE_PERIOD.as_millis(),
            run.drone_log.display(),
            run.base_log.display()
        );
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    }
    let (total, hop): (Vec<f64>, Vec<f64>) =
        m.ticks.iter().map(|t| (t.total_ms, t.hop_ms())).unzip();
    println!(
        "BENCH base_station p50_ms={:.2} p99_ms={:.2} hop_p99_ms={:.2} missed={}",
        quantile(&total, 0.5),
        quantile(&total, 0.99),
        quantile(&hop, 0.99),
        m.missed
    );
    Ok(())
}

fn measure(run: &harness::split_run::SplitRun, wake: Vec<f64>) -> anyhow::Result<Measured> {
    let drone = read(&run.drone_log).map_err(|e| anyhow::anyhow!("{e}"))?;
    let base = read(&run.base_log).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(Measured {
        ticks: latencies(&drone, &base),
        rtt: base
            .offsets
            .iter()
            .map(|o| o.last_rtt_ns as f64 * 1e-6)
            .collect(),
        wake,
        missed: missed_by(&drone, u64::MAX),
        offset_s: base
            .offsets
            .last()
            .map_or(f64::NAN, |o| o.offset_ns as f64 * 1e-9),
    })
}

fn table(m: &Measured, planner: &str) -> String {
    let col = |f: fn(&TickLatency) -> f64| m.ticks.iter().map(f).collect::<Vec<f64>>();
    let row = |name: &str, v: &[f64]| {
        format!(
            "| {name} | {:.2} | {:.2} | {:.2} |",
            quantile(v, 0.5),
            quantile(v, 0.99),
            quantile(v, 1.0)
        )
    };
    [
        format!(
            "{planner} on the base station; {} ticks; the base station's clock measured {:+.4} s from the drone side's (set: -7 s); {} missed deadlines\n",
            m.ticks.len(),
            m.offset_s,
            m.missed
        ),
        "| ms | p50 | p99 | max |".into(),
        "|---|---|---|---|".into(),
        row("observation → command across the hop (drone side to base station and back)", &col(|t| t.total_ms)),
        row("… without the hop (the tick's wait and the planning)", &col(|t| t.total_ms - t.hop_ms())),
        row("the hop (the observation's way out, the command's way back)", &col(|t| t.hop_ms())),
        row("… the observation's way out", &col(|t| t.out_ms)),
        row("… the command's way back", &col(|t| t.back_ms)),
        row(&format!("the tunnels' round trip ({} clock probes)", m.rtt.len()), &m.rtt),
        row(&format!("a thread's wake-up on this machine ({} sleeps)", m.wake.len()), &m.wake),
    ]
    .join("\n")
}

fn write_ticks(path: &Path, ticks: &[TickLatency]) -> anyhow::Result<()> {
    let first = ticks.first().map_or(0, |t| t.arrived_ns);
    let mut csv = String::from("arrived_s,total_ms,out_ms,back_ms\n");
    for t in ticks {
        csv += &format!(
            "{:.3},{:.3},{:.3},{:.3}\n",
            t.arrived_ns.saturating_sub(first) as f64 * 1e-9,
            t.total_ms,
            t.out_ms,
            t.back_ms
        );
    }
    std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))
}
