//! [`LoopStats`]: loop-body timing percentiles and fault counters, without allocation per tick.

/// Loop bodies kept for the percentiles of one report window.
pub const WINDOW: usize = 1024;

/// Timing of the loop bodies since the last report, plus counters since start.
#[derive(Debug, Clone)]
pub struct LoopStats {
    window_us: Box<[f32; WINDOW]>,
    scratch_us: Box<[f32; WINDOW]>,
    len: usize,
    next: usize,
    max_us: f32,
    /// Loop iterations since start.
    pub loop_count: u64,
    /// Missed deadlines since start.
    pub missed_deadlines: u64,
    /// Messages lost or dropped since start (the process adds what its ports report).
    pub dropped_messages: u64,
}

/// Percentiles of one report window.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimingSummary {
    /// Median.
    pub p50_us: f32,
    /// 99th percentile.
    pub p99_us: f32,
    /// Longest.
    pub max_us: f32,
    /// Loop bodies in the window.
    pub samples: usize,
}

impl Default for LoopStats {
    fn default() -> Self {
        Self {
            window_us: Box::new([0.0; WINDOW]),
            scratch_us: Box::new([0.0; WINDOW]),
            len: 0,
            next: 0,
            max_us: 0.0,
            loop_count: 0,
            missed_deadlines: 0,
            dropped_messages: 0,
        }
    }
}

impl LoopStats {
    /// The state a health report gives: degraded once any deadline was missed.
    pub fn state(&self) -> shared_types::ProcessState {
        if self.missed_deadlines > 0 {
            shared_types::ProcessState::Degraded
        } else {
            shared_types::ProcessState::Running
        }
    }

    /// Records one loop body's duration (the newest `WINDOW` are kept).
    pub fn record(&mut self, body: std::time::Duration) {
        let us = body.as_secs_f32() * 1e6;
        self.window_us[self.next] = us;
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
        self.max_us = self.max_us.max(us);
        self.loop_count += 1;
    }

    /// Percentiles of the loop bodies since the last call, which starts a new window.
    pub fn take_summary(&mut self) -> TimingSummary {
        let n = self.len;
        if n == 0 {
            return TimingSummary::default();
        }
        let s = &mut self.scratch_us[..n];
        s.copy_from_slice(&self.window_us[..n]);
        s.sort_unstable_by(f32::total_cmp);
        let at = |q: f64| s[((q * (n - 1) as f64).round() as usize).min(n - 1)];
        let summary = TimingSummary {
            p50_us: at(0.50),
            p99_us: at(0.99),
            max_us: self.max_us,
            samples: n,
        };
        self.len = 0;
        self.next = 0;
        self.max_us = 0.0;
        summary
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn percentiles_of_a_known_window_and_reset_after() {
        let mut s = LoopStats::default();
        for us in 1..=100 {
            s.record(Duration::from_micros(us));
        }
        let t = s.take_summary();
        assert_eq!(t.samples, 100);
        assert!((t.p50_us - 50.5).abs() <= 1.0, "{t:?}");
        assert!((t.p99_us - 99.0).abs() <= 1.0, "{t:?}");
        assert!((t.max_us - 100.0).abs() < 0.01);
        assert_eq!(s.loop_count, 100);
        assert_eq!(s.take_summary(), TimingSummary::default());
    }

    #[test]
    fn the_window_keeps_only_the_newest_bodies() {
        let mut s = LoopStats::default();
        for _ in 0..WINDOW {
            s.record(Duration::from_millis(10));
        }
        for _ in 0..WINDOW {
            s.record(Duration::from_micros(1));
        }
        let t = s.take_summary();
        assert_eq!(t.samples, WINDOW);
        assert!(t.p99_us < 2.0, "{t:?}");
        assert!(
            t.max_us >= 10_000.0,
            "the max covers the whole report window"
        );
    }
}
