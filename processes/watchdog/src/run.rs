//! The watchdog's loop: hear every Health report, and SIGKILL a process silent past its
//! bound, so that its supervisor (the launcher) restarts it per its policy — the link with
//! `--take-over`, which hovers the drone; any other process ends the run, whose ordered
//! stop lands it.

use std::process::ExitCode;
use std::time::Duration;

use runtime::config::ClockMode;
use runtime::{monotonic_ns, HealthReporter, LoopStats, ProcessContext};
use shared_types::topics::HEALTH;
use shared_types::ProcessState;

use crate::liveness::{Liveness, Silent, WatchdogConfig};

/// Whether `pid` is still the process named `process` (its `comm`, which the kernel cuts at
/// 15 bytes): a pid the kernel gave to another process since is never killed.
fn is_process(pid: u32, process: &str) -> bool {
    let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
    let name: String = process.chars().take(15).collect();
    comm.trim_end() == name
}

/// Kills the silent process; says what it did.
fn kill(s: &Silent, killed: &mut u64) {
    if s.pid == std::process::id() || !is_process(s.pid, &s.process) {
        tracing::info!(
            process = s.process,
            pid = s.pid,
            "silent, but gone: nothing to kill"
        );
        return;
    }
    // SAFETY: kill(2) on a pid just checked to be the named process.
    let r = unsafe { libc::kill(s.pid as libc::pid_t, libc::SIGKILL) };
    if r == 0 {
        *killed += 1;
        tracing::warn!(
            process = s.process,
            pid = s.pid,
            silent_s = s.silent_s,
            "hung: killed"
        );
        // On stdout too, for whoever supervises (the launcher shows it, tests wait for it).
        println!(
            "watchdog: {} (pid {}) silent for {:.2} s: killed",
            s.process, s.pid, s.silent_s
        );
    } else {
        tracing::warn!(
            process = s.process,
            pid = s.pid,
            "kill: {}",
            std::io::Error::last_os_error()
        );
    }
}

/// Runs until shutdown. In lockstep nothing is watched: a process waiting for its inputs
/// is silent by design there, and no drone is in the air.
pub fn run(cfg: &WatchdogConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let health_sub = ctx.bus.subscriber(HEALTH, 256)?;
    let mut health = HealthReporter::new(&ctx.bus, "watchdog")?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Running, 0)?;
    let watching = ctx.clock.mode == ClockMode::Realtime;
    if !watching {
        tracing::info!("lockstep clock: nothing to watch");
    }
    let mut liveness = Liveness::new(cfg.clone());
    let poll = Duration::from_secs_f64(cfg.poll_s);
    let mut killed = 0u64;
    while !ctx.shutdown.requested() {
        let _ = health_sub.wait_wakeup(poll)?;
        let now = monotonic_ns();
        health_sub.drain(|h| {
            let working = matches!(
                h.process_state(),
                Some(ProcessState::Running | ProcessState::Degraded)
            );
            liveness.heard(h.process.as_str(), h.pid, working, now);
        })?;
        if watching {
            liveness.expire(now, |s| kill(&s, &mut killed));
        }
        // Kills count as the watchdog's missed deadlines: each is a deadline someone missed.
        stats.missed_deadlines = killed;
        health.maybe_report(&mut stats, ProcessState::Running, 0)?;
    }
    let _ = health.report(&mut stats, ProcessState::Stopping, 0);
    println!("watchdog: {killed} hung process(es) killed");
    runtime::linger();
    Ok(ExitCode::SUCCESS)
}
