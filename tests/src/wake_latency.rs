//! [`WakeSampler`]: how late a sleeping thread wakes on this machine, sampled beside a run.
//! Every message that crosses between hosts wakes several threads on its way (the sender's
//! tunnel, Zenoh's, the receiver's tunnel, the subscriber), so this is the floor under what
//! any of them can promise, measured in the same invocation (a virtual machine's stolen time
//! shows here first).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A thread that sleeps `period` again and again and records how late each wake-up was.
pub struct WakeSampler {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Vec<f64>>,
}

impl WakeSampler {
    /// Starts sampling.
    pub fn start(period: Duration) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut late_ms = Vec::with_capacity(1 << 16);
            while !flag.load(Ordering::Relaxed) {
                let t = Instant::now();
                std::thread::sleep(period);
                late_ms.push(t.elapsed().saturating_sub(period).as_secs_f64() * 1e3);
            }
            late_ms
        });
        Self { stop, thread }
    }

    /// Stops; each wake-up's lateness, ms.
    pub fn stop(self) -> Vec<f64> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_wake_up_is_recorded_and_none_is_early() {
        let s = WakeSampler::start(Duration::from_millis(1));
        std::thread::sleep(Duration::from_millis(50));
        let late = s.stop();
        // 50 ms of 1 ms sleeps: some, and never more than fit.
        assert!(!late.is_empty() && late.len() <= 51, "{}", late.len());
        assert!(late.iter().all(|&l| l >= 0.0));
    }
}
