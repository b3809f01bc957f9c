//! The probe's loop: a 5 ms tick, each topic sent when its period is due.

use std::process::ExitCode;
use std::time::Duration;

use runtime::{Bus, EventLoop, Flow, HealthReporter, LoopStats, Publisher, Shutdown, Wake};
use serde::Deserialize;
use shared_types::topics::{visit_topics, HEALTH};
use shared_types::{ProcessState, Topic, TopicVisitor, WireMessage};

/// The `[bus_probe]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// Seconds to publish.
    pub duration_s: f64,
}

trait Source {
    fn topic(&self) -> &'static str;
    fn period_ns(&self) -> u64;
    fn send(&mut self, now_ns: u64) -> anyhow::Result<()>;
    fn sent(&self) -> u64;
}

struct Typed<T: WireMessage> {
    publisher: Publisher<T>,
    period_ns: u64,
}

impl<T: WireMessage> Source for Typed<T> {
    fn topic(&self) -> &'static str {
        self.publisher.topic().info.name
    }

    fn period_ns(&self) -> u64 {
        self.period_ns
    }

    fn send(&mut self, now_ns: u64) -> anyhow::Result<()> {
        let mut msg = T::default();
        msg.header_mut().step = self.publisher.sent();
        msg.header_mut().stamp_ns = now_ns;
        self.publisher.send(msg)?;
        Ok(())
    }

    fn sent(&self) -> u64 {
        self.publisher.sent()
    }
}

struct Sources<'a> {
    bus: &'a Bus,
    sources: Vec<(Box<dyn Source>, u64)>,
    error: Option<anyhow::Error>,
}

impl TopicVisitor for Sources<'_> {
    fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
        // Health is this process's own report, not a synthetic one.
        if self.error.is_some() || topic.info.name == HEALTH.info.name {
            return;
        }
        // Sporadic topics are sent once a second.
        let rate = if topic.info.rate_hz > 0.0 {
            topic.info.rate_hz
        } else {
            1.0
        };
        match self.bus.publisher(topic) {
            Ok(publisher) => self.sources.push((
                Box::new(Typed {
                    publisher,
                    period_ns: (1e9 / rate) as u64,
                }),
                0,
            )),
            Err(e) => self.error = Some(e.into()),
        }
    }
}

/// Publishes for `cfg.duration_s`, then prints `sent <topic> <count>` per topic.
pub fn run(cfg: &ProbeConfig, bus: &Bus, shutdown: &Shutdown) -> anyhow::Result<ExitCode> {
    let mut sources = Sources {
        bus,
        sources: Vec::new(),
        error: None,
    };
    visit_topics(&mut sources);
    if let Some(e) = sources.error {
        return Err(e);
    }
    let mut sources = sources.sources;
    let mut health = HealthReporter::new(bus, "bus_probe")?;
    let mut stats = LoopStats::default();
    let start = runtime::monotonic_ns();
    let end = start + (cfg.duration_s * 1e9) as u64;
    for (_, due) in &mut sources {
        *due = start;
    }
    let mut failure = None;
    EventLoop::new().interval(Duration::from_millis(5)).run(
        shutdown,
        &mut stats,
        |wake, stats| {
            if wake != Wake::Tick {
                return Flow::Continue;
            }
            let now = runtime::monotonic_ns();
            if now >= end {
                return Flow::Stop;
            }
            for (source, due) in &mut sources {
                if now >= *due {
                    if let Err(e) = source.send(now) {
                        failure = Some(e);
                        return Flow::Stop;
                    }
                    *due += source.period_ns();
                }
            }
            if let Err(e) = health.maybe_report(stats, ProcessState::Running, 0) {
                failure = Some(e.into());
                return Flow::Stop;
            }
            Flow::Continue
        },
    )?;
    health.report(&mut stats, ProcessState::Stopping, 0)?;
    for (source, _) in &sources {
        println!("sent {} {}", source.topic(), source.sent());
    }
    println!("sent {} {}", HEALTH.info.name, health.sent());
    match failure {
        Some(e) => Err(e),
        None => Ok(ExitCode::SUCCESS),
    }
}
