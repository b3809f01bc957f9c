//! The logger's drain against a disk slower than the bus: observations published at
//! `--rate` a second for `--seconds`, drained by the logger's own sinks into its write queue,
//! whose writer is let through only `--disk-rate` messages a second. What the disk cannot
//! take is dropped from the queue and counted; the bus side loses nothing, because draining
//! never waits for the disk.
//!
//! `cargo run --release -p logger --example stalled_disk [-- --rate 2000 --disk-rate 500
//! --seconds 3]`
//!
//! Each observation is queued twice (its own channel and its `foxglove.Point2`). Prints the
//! figures and, last, `BENCH logger_stalled_disk drained_per_s=… written=… queue_dropped=…
//! not_logged=… bus_lost=…`.

use std::time::{Duration, Instant};

use flight_log::LogWriter;
use logger::foxglove_view::ImageSampling;
use logger::log_queue::{LogQueue, WriterOptions};
use logger::sink::SinkBuilder;
use runtime::{Bus, BusConfig};
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::PayloadObservation;

fn arg(args: &[String], name: &str, default: f64) -> Result<f64, String> {
    match args.iter().position(|a| a == name) {
        Some(i) => args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| format!("{name} needs a number")),
        None => Ok(default),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (rate, disk_rate, seconds) = (
        arg(&args, "--rate", 2000.0)?,
        arg(&args, "--disk-rate", 500.0)?,
        arg(&args, "--seconds", 3.0)?,
    );
    let prefix = format!("lft_stalled_disk_{}_", std::process::id());
    let cfg = BusConfig::with_prefix(&prefix);
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir)?;
    let bus = Bus::open(&cfg, "stalled_disk")?;
    let mut log = LogWriter::create(&dir.join("bench.mcap"), 3)?;
    let no_images = ImageSampling {
        rate_hz: 0.0,
        width_px: 320,
    };
    let sinks = SinkBuilder::build(&bus, &mut log, no_images)?.topics;
    // The disk: one token per message written, at `disk_rate`.
    let (tokens, gate) = crossbeam_channel::unbounded();
    let disk = std::thread::spawn(move || {
        let period = Duration::from_secs_f64(1.0 / disk_rate);
        while tokens.send(()).is_ok() {
            std::thread::sleep(period);
        }
    });
    let mut queue = LogQueue::spawn_gated(log, 1024, WriterOptions::default(), Some(gate))?;
    let mut publisher = bus.publisher(PAYLOAD_OBSERVATION)?;
    let since_ns = runtime::monotonic_ns();
    let start = Instant::now();
    let period = Duration::from_secs_f64(1.0 / rate);
    let mut sent = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        let mut o = PayloadObservation::default();
        o.header.step = sent;
        publisher.send(o)?;
        sent += 1;
        for sink in &sinks {
            sink.drain(&mut queue)?;
        }
        let due = period * sent as u32;
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
    }
    let drained_s = start.elapsed().as_secs_f64();
    for sink in &sinks {
        sink.drain(&mut queue)?;
    }
    let ledgers = runtime::send_ledger::read_ledgers(&prefix);
    let loss = sinks
        .iter()
        .find(|s| s.topic() == PAYLOAD_OBSERVATION.info.name)
        .map(|s| s.loss(&ledgers, since_ns, true))
        .ok_or("no observation sink")?;
    let dropped = queue.dropped();
    let end = queue.finish();
    let written = end.log.finish()?;
    drop(disk);
    drop((publisher, sinks, bus));
    runtime::close_domain(&cfg)?;
    std::fs::remove_dir_all(&dir)?;

    let bus_lost = loss.lost - loss.not_logged;
    println!(
        "stalled_disk: {sent} observations at {rate:.0}/s for {seconds} s into a disk of \
         {disk_rate:.0} messages/s"
    );
    println!(
        "{:<34} {:>10}",
        "observations drained per s",
        format!("{:.0}", sent as f64 / drained_s)
    );
    println!("{:<34} {:>10}", "records written (obs. + points)", written);
    println!("{:<34} {:>10}", "records dropped from the queue", dropped);
    println!("{:<34} {:>10}", "observations not logged", loss.not_logged);
    println!("{:<34} {:>10}", "observations lost on the bus", bus_lost);
    println!(
        "BENCH logger_stalled_disk drained_per_s={:.0} written={written} queue_dropped={dropped} not_logged={} bus_lost={bus_lost}",
        sent as f64 / drained_s,
        loss.not_logged
    );
    Ok(())
}
