//! The logger's loop: drain every topic into the log as it arrives, flush on a period,
//! finish the file on shutdown.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use flight_log::{LogWriter, RunMetadata, RUN_METADATA};
use runtime::config::MissionFile;
use runtime::{Bus, EventLoop, Flow, HealthReporter, Input, LoopStats, Shutdown, Wake};
use serde::Deserialize;
use serde_inline_default::serde_inline_default;

use shared_types::ProcessState;

use crate::foxglove_view::ImageSampling;
use crate::live::LiveView;
use crate::log_queue::{LogQueue, WriterEnd, WriterOptions, QUEUE_MESSAGES};
use crate::loss::TopicLoss;
use crate::sink::{FrameSink, SinkBuilder, Sinks, TopicSink};

/// The `[logger]` section.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoggerConfig {
    /// Directory for logs, relative to the mission file.
    pub dir: PathBuf,
    /// Longest time between flushes.
    pub flush_period_s: f64,
    /// zstd level of the chunks.
    #[serde_inline_default(3)]
    pub compression_level: u32,
    /// Messages queued for the writer thread at most; while the disk does not keep up,
    /// what finds the queue full is dropped and counted as lost.
    #[serde_inline_default(QUEUE_MESSAGES)]
    pub queue_messages: usize,
    /// Camera images logged per second at most, from the frame service (a `camera =
    /// "pixels"` simulation, or the tracker's camera); 0 logs none.
    #[serde_inline_default(10.0)]
    pub image_rate_hz: f64,
    /// Width of a logged image at most: frames shrink by the smallest whole factor that
    /// fits (640 → 320 by default).
    #[serde_inline_default(320)]
    pub image_width_px: usize,
    /// JPEG quality of the logged images, 1–100.
    #[serde_inline_default(75)]
    pub jpeg_quality: u8,
    /// Serve the log's channels live to the Foxglove app on this address
    /// (`"127.0.0.1:8765"`; needs the `live` feature). None by default.
    #[serde(default)]
    pub live: Option<std::net::SocketAddr>,
    /// The flight's `dataset` record (the mission's `[dataset]`, `--label`); not a key.
    #[serde(skip)]
    pub dataset: Option<RunMetadata>,
}

impl LoggerConfig {
    /// Reads and checks `[logger]`; `dir` is resolved against the mission file.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut cfg: LoggerConfig = mission.section("logger")?;
        cfg.dir = mission.resolve(&cfg.dir);
        if !(cfg.flush_period_s > 0.0 && cfg.flush_period_s <= 60.0) {
            return Err(mission
                .invalid("logger.flush_period_s", "must be in (0, 60] seconds")
                .into());
        }
        if cfg.queue_messages == 0 {
            return Err(mission
                .invalid("logger.queue_messages", "must be at least 1")
                .into());
        }
        if !(cfg.image_rate_hz >= 0.0 && cfg.image_rate_hz <= 60.0) {
            return Err(mission
                .invalid("logger.image_rate_hz", "must be in [0, 60] images a second")
                .into());
        }
        if !(16..=4096).contains(&cfg.image_width_px) {
            return Err(mission
                .invalid("logger.image_width_px", "must be in [16, 4096] pixels")
                .into());
        }
        if !(1..=100).contains(&cfg.jpeg_quality) {
            return Err(mission
                .invalid("logger.jpeg_quality", "JPEG qualities are 1..=100")
                .into());
        }
        if cfg.live.is_some() && !cfg!(feature = "live") {
            return Err(mission
                .invalid(
                    "logger.live",
                    "this logger was built without the live view; build it with \
                     `cargo build --release -p logger --features live` (or \
                     LF_FEATURES=logger/live scripts/launch.sh)",
                )
                .into());
        }
        if !(1..=19).contains(&cfg.compression_level) {
            return Err(mission
                .invalid("logger.compression_level", "zstd levels are 1..=19")
                .into());
        }
        Ok(cfg)
    }
}

fn git_describe(dir: &Path) -> String {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--tags"])
        .current_dir(dir)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|| "unknown".to_owned())
}

fn run_metadata(
    mission: &MissionFile,
    bus: &Bus,
    clock_mode: runtime::config::ClockMode,
) -> anyhow::Result<RunMetadata> {
    let launch = mission.launch()?;
    let mut meta = RunMetadata::new();
    meta.insert("config_path".into(), mission.path().display().to_string());
    meta.insert("config".into(), mission.text().to_owned());
    meta.insert("seed".into(), launch.seed.to_string());
    meta.insert("prefix".into(), bus.prefix());
    // The mode actually flown (`--clock` may override the file's `[clock] mode`).
    let mode = match clock_mode {
        runtime::config::ClockMode::Lockstep => "lockstep",
        runtime::config::ClockMode::Realtime => "realtime",
    };
    meta.insert("clock_mode".into(), mode.to_owned());
    let dir = mission.path().parent().unwrap_or(Path::new("."));
    meta.insert("git_describe".into(), git_describe(dir));
    meta.insert(
        "start_realtime_ns".into(),
        runtime::realtime_ns().to_string(),
    );
    meta.insert(
        "start_monotonic_ns".into(),
        runtime::monotonic_ns().to_string(),
    );
    meta.insert("logger_pid".into(), std::process::id().to_string());
    Ok(meta)
}

/// Records until shutdown; the file is finished (summary, index, footer) on the way out,
/// also after an error, so nothing already recorded is lost.
pub fn run(
    cfg: &LoggerConfig,
    mission: &MissionFile,
    bus: &Bus,
    shutdown: &Shutdown,
    output: &Path,
    clock_mode: runtime::config::ClockMode,
) -> anyhow::Result<ExitCode> {
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating log directory {}", dir.display()))?;
    }
    // The file is written under a temporary name until every topic is subscribed, then
    // renamed: whoever waits for the log file to appear (the launcher) then knows the logger
    // hears everything (a topic without history loses what is sent before it subscribes).
    let mut part = output.as_os_str().to_owned();
    part.push(".part");
    let part = std::path::PathBuf::from(part);
    let mut log = LogWriter::create(&part, cfg.compression_level)?;
    log.write_metadata(RUN_METADATA, &run_metadata(mission, bus, clock_mode)?)?;
    if let Some(record) = &cfg.dataset {
        log.write_metadata(flight_log::DATASET_METADATA, record)?;
    }
    let sampling = ImageSampling {
        rate_hz: cfg.image_rate_hz,
        width_px: cfg.image_width_px,
    };
    let Sinks {
        topics: sinks,
        frames,
    } = SinkBuilder::build(bus, &mut log, sampling)?;
    log.flush()?;
    std::fs::rename(&part, output)
        .with_context(|| format!("renaming {} to {}", part.display(), output.display()))?;
    log.renamed(output);
    let live = match cfg.live {
        Some(address) => {
            let live = LiveView::start(address, log.channels())?;
            println!(
                "live view: ws://{} (Foxglove: Open connection → Foxglove WebSocket)",
                live.address()
            );
            Some(live)
        }
        None => None,
    };
    let options = WriterOptions {
        jpeg_quality: cfg.jpeg_quality,
        live,
        ..WriterOptions::default()
    };
    let mut queue = LogQueue::spawn(log, cfg.queue_messages, options)
        .context("starting the log's writer thread")?;
    let (prefix, since_ns) = (&bus.prefix(), runtime::monotonic_ns());
    let mut health = HealthReporter::new(bus, "logger")?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Running, 0)?;
    tracing::info!(path = %output.display(), topics = sinks.len(), "recording");
    let failure = record(
        cfg,
        (&sinks, &frames),
        &mut queue,
        &mut health,
        &mut stats,
        shutdown,
        (prefix, since_ns),
    )?;

    let drain_all = |queue: &mut LogQueue| {
        for sink in &sinks {
            if let Err(e) = sink.drain(queue) {
                tracing::warn!(topic = sink.topic(), "final drain: {e}");
            }
        }
    };
    drain_all(&mut queue);
    // The final health report (with every loss known) goes into the log too. Its own
    // message is sent and drained alike, so the losses stay what they are now.
    let losses = topic_losses(&sinks, prefix, since_ns, true);
    let lost = total(&losses).lost;
    stats.dropped_messages = lost;
    if let Err(e) = health.report(&mut stats, ProcessState::Stopping, 0) {
        tracing::warn!("final health report: {e}");
    }
    drain_all(&mut queue);
    queue.metadata(flight_log::LOSS_METADATA, loss_record(&losses));
    finish(queue.finish(), output, lost, failure)
}

/// Drains every topic into the queue as messages arrive and asks for a flush every period,
/// until shutdown or a failure (returned: the file is still finished).
fn record(
    cfg: &LoggerConfig,
    (sinks, frames): (&[Box<dyn TopicSink>], &FrameSink),
    queue: &mut LogQueue,
    health: &mut HealthReporter,
    stats: &mut LoopStats,
    shutdown: &Shutdown,
    (prefix, since_ns): (&str, u64),
) -> anyhow::Result<Option<anyhow::Error>> {
    let mut failure: Option<anyhow::Error> = None;
    let mut warned_behind = false;
    let mut event_loop = EventLoop::new();
    for sink in sinks {
        event_loop = event_loop.input(Input::new(sink.as_ref(), None));
    }
    // The frames' input comes after every topic's.
    event_loop = event_loop.input(Input::new(frames, None));
    event_loop
        .interval(Duration::from_secs_f64(cfg.flush_period_s))
        .run(shutdown, stats, |wake, stats| {
            let result = match wake {
                Wake::Data(i) if i == sinks.len() => {
                    frames.drain(queue).map(|_| ()).map_err(Into::into)
                }
                Wake::Data(i) => sinks[i].drain(queue).map(|_| ()).map_err(Into::into),
                Wake::Tick => (|| -> anyhow::Result<()> {
                    // Drain everything first, so a flush covers all that arrived.
                    frames.drain(queue)?;
                    for sink in sinks {
                        sink.drain(queue)?;
                    }
                    queue.flush();
                    if queue.writer_stopped() {
                        anyhow::bail!("the log's writer stopped (a failed write)");
                    }
                    let losses = total(&topic_losses(sinks, prefix, since_ns, false));
                    if losses.not_logged > 0 && !warned_behind {
                        warned_behind = true;
                        tracing::warn!(
                            "the disk does not keep up: messages are dropped from the full \
                             write queue ({} so far; logger.queue_messages = {})",
                            losses.not_logged,
                            cfg.queue_messages
                        );
                    }
                    stats.dropped_messages = losses.lost;
                    health.maybe_report(stats, ProcessState::Running, 0)?;
                    Ok(())
                })(),
                Wake::MissedDeadline(_) => Ok(()),
            };
            match result {
                Ok(()) => Flow::Continue,
                Err(e) => {
                    failure = Some(e);
                    Flow::Stop
                }
            }
        })?;
    Ok(failure)
}

/// Finishes the file the writer gives back; a failed write is an error that says what the
/// file still holds.
fn finish(
    end: WriterEnd,
    output: &Path,
    lost: u64,
    failure: Option<anyhow::Error>,
) -> anyhow::Result<ExitCode> {
    let path = output.display();
    if let Some(e) = end.error {
        // What was flushed before the failure is in the file; try to close it properly.
        let closed = end.log.finish().is_ok();
        println!("log: {path}");
        return Err(anyhow::Error::new(e).context(format!(
            "the log's writes failed; it holds what was flushed before{}",
            if closed {
                ""
            } else {
                " (read it up to its last flush)"
            }
        )));
    }
    let messages = end.log.finish()?;
    tracing::info!(path = %path, messages, lost, "log finished");
    println!("log: {path}");
    match failure {
        Some(e) => Err(e.context(format!("recording {path}"))),
        None => Ok(ExitCode::SUCCESS),
    }
}

/// Each topic's loss; `is_final` as for [`crate::loss::topic_loss`].
fn topic_losses(
    sinks: &[Box<dyn TopicSink>],
    prefix: &str,
    since_ns: u64,
    is_final: bool,
) -> Vec<(&'static str, TopicLoss)> {
    let ledgers = runtime::send_ledger::read_ledgers(prefix);
    sinks
        .iter()
        .map(|s| (s.topic(), s.loss(&ledgers, since_ns, is_final)))
        .collect()
}

/// The topics' losses together.
fn total(losses: &[(&'static str, TopicLoss)]) -> TopicLoss {
    let mut total = TopicLoss::default();
    for (_, l) in losses {
        total += *l;
    }
    total
}

/// What never reached the log, per topic and the publisher instances never heard, as the
/// record for its summary (`logger info` shows it).
fn loss_record(losses: &[(&'static str, TopicLoss)]) -> flight_log::RunMetadata {
    let all = total(losses);
    let mut record: flight_log::RunMetadata = losses
        .iter()
        .map(|(topic, l)| ((*topic).to_owned(), l.lost.to_string()))
        .collect();
    record.insert(flight_log::LOSS_TOTAL.into(), all.lost.to_string());
    record.insert(
        flight_log::LOSS_UNHEARD_PUBLISHERS.into(),
        all.unheard_publishers.to_string(),
    );
    record.insert(
        flight_log::LOSS_UNHEARD_MESSAGES.into(),
        all.unheard_messages.to_string(),
    );
    record.insert(
        flight_log::LOSS_NOT_LOGGED.into(),
        all.not_logged.to_string(),
    );
    record
}
