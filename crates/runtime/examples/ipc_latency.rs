//! One-way latency between two processes over the bus, event-driven wake-up.
//!
//! `cargo run --release -p runtime --example ipc_latency -- --messages 5000 --rate-hz 1000`
//!
//! The example re-executes itself as the publisher process; this process subscribes, waits
//! on a WaitSet, and measures `monotonic_ns() at receive − header.stamp_ns set just before
//! send` (CLOCK_MONOTONIC is shared by all processes of the machine). Prints a table and, last,
//! `BENCH ipc_latency p50_us=… p99_us=… max_us=… lost=…`.

use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Parser;
use runtime::{close_domain, Bus, BusConfig, EventLoop, Flow, Input, LoopStats, Shutdown, Wake};
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::PayloadObservation;

#[derive(Debug, Parser)]
struct Args {
    /// Messages to send.
    #[arg(long, default_value_t = 5000)]
    messages: u64,
    /// Send rate.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Internal: run as the publisher on this prefix.
    #[arg(long, hide = true)]
    publisher_prefix: Option<String>,
}

fn publisher(prefix: &str, args: &Args) -> anyhow::Result<()> {
    let bus = Bus::open(&BusConfig::with_prefix(prefix), "bench_publisher")?;
    let mut publisher = bus.publisher(PAYLOAD_OBSERVATION)?;
    if !publisher.wait_for_subscribers(1, Duration::from_secs(10)) {
        bail!("no subscriber connected");
    }
    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
    let start = Instant::now();
    for i in 0..args.messages {
        let due = start + period.mul_f64(i as f64);
        // Sleep most of the way, spin the last stretch: the schedule, not the sleep
        // granularity, sets the send times.
        while let Some(left) = due.checked_duration_since(Instant::now()) {
            if left > Duration::from_micros(200) {
                std::thread::sleep(left - Duration::from_micros(150));
            } else {
                std::hint::spin_loop();
            }
        }
        let mut msg = PayloadObservation::default();
        msg.header.step = i;
        msg.header.stamp_ns = runtime::monotonic_ns();
        publisher.send(msg)?;
    }
    Ok(())
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// How late a 1 ms sleep wakes on this machine, in µs, sorted: the scheduling floor under
/// any IPC figure (on a VM, stalls of tens of ms happen with no IPC at all).
fn sleep_overshoot_us(samples: usize) -> Vec<f64> {
    let mut over: Vec<f64> = (0..samples)
        .map(|_| {
            let t = Instant::now();
            std::thread::sleep(Duration::from_millis(1));
            (t.elapsed().as_secs_f64() * 1e6 - 1000.0).max(0.0)
        })
        .collect();
    over.sort_by(f64::total_cmp);
    over
}

fn main() -> anyhow::Result<ExitCode> {
    let args = Args::parse();
    if let Some(prefix) = &args.publisher_prefix {
        publisher(prefix, &args)?;
        return Ok(ExitCode::SUCCESS);
    }
    if !args.rate_hz.is_finite() || args.rate_hz <= 0.0 || args.messages == 0 {
        bail!("--rate-hz must be positive and --messages at least 1");
    }
    let prefix = format!("lfbench_{}_", std::process::id());
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "bench_subscriber")?;
    let sub = bus.subscriber(PAYLOAD_OBSERVATION, 256)?;
    let mut child = Command::new(std::env::current_exe()?)
        .args(["--messages", &args.messages.to_string()])
        .args(["--rate-hz", &args.rate_hz.to_string()])
        .args(["--publisher-prefix", &prefix])
        .spawn()
        .context("starting the publisher process")?;

    let mut latencies_us = Vec::with_capacity(args.messages as usize);
    let mut last_step = None;
    let expected_s = args.messages as f64 / args.rate_hz;
    let give_up = Instant::now() + Duration::from_secs_f64(expected_s + 10.0);
    let mut stats = LoopStats::default();
    EventLoop::new()
        .input(Input::of(&sub).deadline(Some(Duration::from_secs(1))))
        .run(&Shutdown::manual(), &mut stats, |wake, _| {
            if let Wake::Data(_) = wake {
                let _ = sub.drain(|m| {
                    let now = runtime::monotonic_ns();
                    latencies_us.push(now.saturating_sub(m.header.stamp_ns) as f64 / 1e3);
                    last_step = Some(m.header.step);
                });
            }
            if last_step == Some(args.messages - 1) || Instant::now() > give_up {
                Flow::Stop
            } else {
                Flow::Continue
            }
        })?;
    let status = child.wait()?;
    let stats = sub.stats();
    drop(sub);
    drop(bus);
    close_domain(&BusConfig::with_prefix(&prefix))?;
    if !status.success() {
        bail!("publisher process failed: {status}");
    }

    let lost = args.messages - latencies_us.len() as u64;
    latencies_us.sort_by(f64::total_cmp);
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("ipc_latency: {} messages at {} Hz, publisher and subscriber in separate processes, {cores} cores", args.messages, args.rate_hz);
    println!("{:<10} {:>10}", "stat", "us");
    for (name, q) in [("p50", 0.5), ("p90", 0.9), ("p99", 0.99), ("p99.9", 0.999)] {
        println!("{name:<10} {:>10.1}", percentile(&latencies_us, q));
    }
    let max = latencies_us.last().copied().unwrap_or(f64::NAN);
    println!("{:<10} {:>10.1}", "max", max);
    let baseline = sleep_overshoot_us(2000);
    println!(
        "machine baseline, 1 ms sleep overshoot (no IPC): p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        percentile(&baseline, 0.5),
        percentile(&baseline, 0.99),
        baseline.last().copied().unwrap_or(f64::NAN)
    );
    println!("{:<10} {:>10}", "received", latencies_us.len());
    println!("{:<10} {:>10}", "lost", lost);
    println!("{:<10} {:>10}", "reordered", stats.reordered);
    println!(
        "BENCH ipc_latency p50_us={:.1} p99_us={:.1} max_us={:.1} lost={lost}",
        percentile(&latencies_us, 0.5),
        percentile(&latencies_us, 0.99),
        max
    );
    Ok(ExitCode::SUCCESS)
}
