//! [`HealthReporter`]: publishes a process's [`Health`] about once a second (or at the
//! period it is given: the heartbeat a watchdog needs to notice a hung process quickly).

use shared_types::topics::HEALTH;
use shared_types::{Health, ProcessState, Text32};

use crate::bus::Bus;
use crate::clock::monotonic_ns;
use crate::error::{BusError, SendError};
use crate::loop_stats::LoopStats;
use crate::publisher::Publisher;

/// Period of health reports.
pub const HEALTH_PERIOD_NS: u64 = 1_000_000_000;

/// Publishes the process's health on the health topic.
#[derive(Debug)]
pub struct HealthReporter {
    publisher: Publisher<Health>,
    process: Text32,
    pid: u32,
    last_report_ns: Option<u64>,
    period_ns: u64,
}

impl HealthReporter {
    /// A reporter for process `name` on `bus`, every [`HEALTH_PERIOD_NS`].
    pub fn new(bus: &Bus, name: &str) -> Result<Self, BusError> {
        Self::with_period(bus, name, HEALTH_PERIOD_NS)
    }

    /// A reporter that reports every `period_ns` (at most as often as the process's loop
    /// calls [`HealthReporter::maybe_report`]).
    pub fn with_period(bus: &Bus, name: &str, period_ns: u64) -> Result<Self, BusError> {
        Ok(Self {
            publisher: bus.publisher(HEALTH)?,
            process: Text32::new(name),
            pid: std::process::id(),
            last_report_ns: None,
            period_ns,
        })
    }

    /// Reports sent so far.
    pub fn sent(&self) -> u64 {
        self.publisher.sent()
    }

    /// Publishes now if a report period has passed since the last one.
    pub fn maybe_report(
        &mut self,
        stats: &mut LoopStats,
        state: ProcessState,
        step: u64,
    ) -> Result<bool, SendError> {
        let now = monotonic_ns();
        if self
            .last_report_ns
            .is_some_and(|t| now.saturating_sub(t) < self.period_ns)
        {
            return Ok(false);
        }
        self.report(stats, state, step)?;
        Ok(true)
    }

    /// Publishes now (also use on state changes and at shutdown).
    pub fn report(
        &mut self,
        stats: &mut LoopStats,
        state: ProcessState,
        step: u64,
    ) -> Result<(), SendError> {
        let now = monotonic_ns();
        let timing = stats.take_summary();
        let mut h = Health {
            process: self.process,
            pid: self.pid,
            state: state.to_wire(),
            loop_p50_us: timing.p50_us,
            loop_p99_us: timing.p99_us,
            loop_max_us: timing.max_us,
            missed_deadlines: stats.missed_deadlines,
            dropped_messages: stats.dropped_messages,
            loop_count: stats.loop_count,
            ..Default::default()
        };
        h.header.step = step;
        h.header.stamp_ns = now;
        self.publisher.send(h)?;
        self.last_report_ns = Some(now);
        Ok(())
    }
}
