//! The soak run: the default process set flown for a long time with a CPU hog pinned on one
//! of the two cores — one long real-time flight, then lockstep flights back to back — and
//! what a slow leak or a drifting deadline would show: missed deadlines, plan-time p50/p99,
//! each process's resident memory at the start and at the end, log size, and for lockstep
//! that every flight reproduces the first and leaves no shared memory behind.
//! `scripts/soak.sh --minutes 30` writes `results/soak.md`; a 2-minute run is a harness test.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::flight::analyze;
use crate::mission_patch::{toml_path, write_patched};
use crate::process_set::ProcessSet;
use crate::{DomainGuard, HarnessError};

/// What to fly.
#[derive(Debug, Clone)]
pub struct SoakPlan {
    /// The mission (e.g. `config/default.toml`).
    pub mission: PathBuf,
    /// TOML merged over it (e.g. another controller).
    pub patch: String,
    /// Length of the real-time flight.
    pub realtime_s: f64,
    /// Wall time spent on lockstep flights.
    pub lockstep_s: f64,
    /// Simulated seconds of each lockstep flight.
    pub lockstep_flight_s: f64,
    /// Spin a thread pinned on CPU 0 throughout.
    pub hog: bool,
    /// Where each flight's mission, log and stderr go.
    pub work_dir: PathBuf,
    /// The built binaries.
    pub bin: PathBuf,
}

/// One process's resident memory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Memory {
    /// The process.
    pub process: String,
    /// RSS once warmed up (real time: after the first 10 s; lockstep: the first flight's
    /// peak), in KiB.
    pub start_kib: u64,
    /// RSS at the end (real time: the last sample before the flight ended; lockstep: the
    /// last flight's peak), in KiB.
    pub end_kib: u64,
}

/// What one phase measured.
#[derive(Debug, Clone, Default)]
pub struct PhaseReport {
    /// "real time" or "lockstep".
    pub phase: &'static str,
    /// Flights flown.
    pub flights: u32,
    /// Simulated seconds flown, all flights.
    pub flown_s: f64,
    /// Wall seconds taken.
    pub wall_s: f64,
    /// Missed deadlines (every process, all flights; from the logs' health reports).
    pub missed_deadlines: u64,
    /// Plan-time median, ms (the worst flight's).
    pub plan_ms_p50: Option<f64>,
    /// Plan-time p99, ms (the worst flight's).
    pub plan_ms_p99: Option<f64>,
    /// Mean tracking error, px (the first flight's).
    pub tracking_error_px: Option<f64>,
    /// Resident memory per process.
    pub memory: Vec<Memory>,
    /// Bytes of log written, all flights.
    pub log_bytes: u64,
    /// Lockstep: every flight's analysis equal to the first's.
    pub identical: Option<bool>,
    /// Shared-memory and iceoryx2 files left after the flights (should be none).
    pub leftovers: usize,
    /// Every process exited 0 on its own or on SIGINT.
    pub clean: bool,
}

/// A thread spinning on CPU 0 until dropped.
struct Hog {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Hog {
    fn start() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET and sched_setaffinity(2)
            // on the calling thread (pid 0) only read and write `set`.
            unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(0, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
            }
            let mut x = 0u64;
            while !flag.load(Ordering::Relaxed) {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Hog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn err(context: &str, e: impl std::fmt::Display) -> HarnessError {
    HarnessError(format!("{context}: {e}"))
}

/// `analyze --json` of a log.
/// One flight of the process set, on its own prefix.
struct Flight {
    dir: PathBuf,
    sim_s: f64,
    clock: &'static str,
}

/// What one flight gave.
struct Flown {
    analysis: serde_json::Value,
    log_bytes: u64,
    /// (process, RSS samples in KiB, in time order).
    rss: Vec<(String, Vec<u64>)>,
    leftovers: usize,
    clean: bool,
}

fn fly(plan: &SoakPlan, f: &Flight) -> Result<Flown, HarnessError> {
    let domain = DomainGuard::new("soak");
    std::fs::create_dir_all(&f.dir).map_err(|e| err(&f.dir.display().to_string(), e))?;
    let mission = f.dir.join("mission.toml");
    let patch = format!(
        "{}\n[bus]\nprefix = \"{}\"\n\n[logger]\ndir = {}\n\n[clock]\nmode = \"{}\"\n\n[sim_world]\nduration_s = {}\n",
        plan.patch,
        domain.prefix(),
        toml_path(&f.dir),
        f.clock,
        f.sim_s
    );
    let processes = write_patched(&plan.mission, &patch, &mission)?;
    let mut set = ProcessSet::new(&mission, domain.prefix(), &f.dir, &plan.bin, &[]);
    for p in &processes {
        set.spawn(p).map_err(|e| err(p, e))?;
        if p == "logger" {
            std::thread::sleep(Duration::from_millis(300));
        }
    }
    let started = Instant::now();
    let limit = Duration::from_secs_f64(f.sim_s * 1.5 + 60.0);
    let mut rss: Vec<(String, Vec<u64>)> =
        processes.iter().map(|p| (p.clone(), Vec::new())).collect();
    // Lockstep flights take seconds: sample them often.
    let sample_every = if f.clock == "realtime" {
        Duration::from_secs(5)
    } else {
        Duration::from_millis(50)
    };
    let mut next_sample = Instant::now() + sample_every.min(Duration::from_millis(200));
    loop {
        std::thread::sleep(Duration::from_millis(20));
        set.reap();
        if set.live("sim_world").is_none() {
            break;
        }
        if Instant::now() >= next_sample {
            next_sample += sample_every;
            for (p, samples) in &mut rss {
                if let Some(kib) = set.rss_kib(p) {
                    samples.push(kib);
                }
            }
        }
        if started.elapsed() > limit {
            set.stop(
                &processes
                    .iter()
                    .rev()
                    .map(String::as_str)
                    .collect::<Vec<_>>(),
            );
            return Err(HarnessError(format!(
                "{}: sim_world did not finish its {} s flight in {:?}",
                f.dir.display(),
                f.sim_s,
                limit
            )));
        }
    }
    let order: Vec<&str> = processes.iter().rev().map(String::as_str).collect();
    let stopped = set.stop(&order);
    let exits_ok = set.procs.iter().all(|p| {
        p.exited
            .as_ref()
            .is_some_and(|(_, how)| how.contains("exit status: 0"))
    });
    let log = set
        .logs
        .first()
        .cloned()
        .ok_or_else(|| HarnessError("no logger in the process set".into()))?;
    let log_bytes = std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
    let analysis = analyze(&plan.bin, &log)?;
    let _ = runtime::close_domain(&runtime::BusConfig::with_prefix(domain.prefix()));
    let left = crate::wait_for_no_leftovers(domain.prefix(), Duration::from_secs(1)).len();
    Ok(Flown {
        analysis,
        log_bytes,
        rss,
        leftovers: left,
        clean: stopped && exits_ok,
    })
}

fn num(v: &serde_json::Value, key: &str) -> Option<f64> {
    v.get(key).and_then(serde_json::Value::as_f64)
}

/// Flies the plan: the real-time phase, then the lockstep phase.
pub fn run(plan: &SoakPlan) -> Result<Vec<PhaseReport>, HarnessError> {
    let _hog = plan.hog.then(Hog::start);
    let mut reports = Vec::new();
    if plan.realtime_s > 0.0 {
        reports.push(realtime_phase(plan)?);
    }
    if plan.lockstep_s > 0.0 {
        reports.push(lockstep_phase(plan)?);
    }
    Ok(reports)
}

/// One real-time flight of `realtime_s`, its memory from the warmed-up sample to the last.
fn realtime_phase(plan: &SoakPlan) -> Result<PhaseReport, HarnessError> {
    let started = Instant::now();
    let f = fly(
        plan,
        &Flight {
            dir: plan.work_dir.join("realtime"),
            sim_s: plan.realtime_s,
            clock: "realtime",
        },
    )?;
    // Warmed up after 10 s (two samples); the end is the last sample.
    let memory = f
        .rss
        .iter()
        .filter_map(|(p, s)| {
            Some(Memory {
                process: p.clone(),
                start_kib: *s.get(1).or(s.first())?,
                end_kib: *s.last()?,
            })
        })
        .collect();
    Ok(PhaseReport {
        phase: "real time",
        flights: 1,
        flown_s: plan.realtime_s,
        wall_s: started.elapsed().as_secs_f64(),
        missed_deadlines: f.analysis["missed_deadlines"].as_u64().unwrap_or(0),
        plan_ms_p50: num(&f.analysis, "plan_ms_p50"),
        plan_ms_p99: num(&f.analysis, "plan_ms_p99"),
        tracking_error_px: num(&f.analysis, "tracking_error_px"),
        memory,
        log_bytes: f.log_bytes,
        identical: None,
        leftovers: f.leftovers,
        clean: f.clean,
    })
}

/// Lockstep flights one after another for `lockstep_s`: each the same flight (compared),
/// memory from the first flight's peaks to the last's.
fn lockstep_phase(plan: &SoakPlan) -> Result<PhaseReport, HarnessError> {
    let started = Instant::now();
    let mut r = PhaseReport {
        phase: "lockstep",
        identical: Some(true),
        clean: true,
        ..Default::default()
    };
    let mut first: Option<(serde_json::Value, Vec<(String, u64)>)> = None;
    let mut last_peaks = Vec::new();
    while r.flights == 0 || started.elapsed().as_secs_f64() < plan.lockstep_s {
        let f = fly(
            plan,
            &Flight {
                dir: plan.work_dir.join(format!("lockstep-{}", r.flights + 1)),
                sim_s: plan.lockstep_flight_s,
                clock: "lockstep",
            },
        )?;
        r.flights += 1;
        r.flown_s += plan.lockstep_flight_s;
        r.missed_deadlines += f.analysis["missed_deadlines"].as_u64().unwrap_or(0);
        for (key, worst) in [
            ("plan_ms_p50", &mut r.plan_ms_p50),
            ("plan_ms_p99", &mut r.plan_ms_p99),
        ] {
            if let Some(v) = num(&f.analysis, key) {
                *worst = Some(worst.map_or(v, |w: f64| w.max(v)));
            }
        }
        r.log_bytes += f.log_bytes;
        r.leftovers += f.leftovers;
        r.clean &= f.clean;
        let peaks: Vec<(String, u64)> = f
            .rss
            .iter()
            .map(|(p, s)| (p.clone(), s.iter().copied().max().unwrap_or(0)))
            .collect();
        // The flights are the same flight: equal analyses, but for the log's name and the
        // plan times (wall-clock measurements).
        let mut a = f.analysis.clone();
        if let Some(o) = a.as_object_mut() {
            for key in ["log", "plan_ms_p50", "plan_ms_p99"] {
                o.remove(key);
            }
        }
        match &first {
            None => {
                r.tracking_error_px = num(&a, "tracking_error_px");
                first = Some((a, peaks.clone()));
            }
            Some((a0, _)) => {
                if *a0 != a {
                    r.identical = Some(false);
                }
            }
        }
        last_peaks = peaks;
    }
    if let Some((_, first_peaks)) = &first {
        r.memory = first_peaks
            .iter()
            .zip(&last_peaks)
            .map(|((p, a), (_, b))| Memory {
                process: p.clone(),
                start_kib: *a,
                end_kib: *b,
            })
            .collect();
    }
    r.wall_s = started.elapsed().as_secs_f64();
    Ok(r)
}

/// The reports as a markdown table.
pub fn table(reports: &[PhaseReport]) -> String {
    let opt = |v: Option<f64>| v.map_or("—".to_owned(), |v| format!("{v:.1}"));
    let mut s = String::from(
        "| phase | flights | flown (s) | wall (s) | missed deadlines | plan p50 / p99 (ms) | tracking error (px) | RSS start → end (MiB) | log (MiB) | flights identical | files left |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let mem: Vec<String> = r
            .memory
            .iter()
            .map(|m| {
                format!(
                    "{} {:.1} → {:.1}",
                    m.process,
                    m.start_kib as f64 / 1024.0,
                    m.end_kib as f64 / 1024.0
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {:.0} | {:.0} | {} | {} / {} | {} | {} | {:.2} | {} | {}{} |",
            r.phase,
            r.flights,
            r.flown_s,
            r.wall_s,
            r.missed_deadlines,
            opt(r.plan_ms_p50),
            opt(r.plan_ms_p99),
            opt(r.tracking_error_px),
            mem.join("; "),
            r.log_bytes as f64 / (1024.0 * 1024.0),
            r.identical.map_or("—", |i| if i { "yes" } else { "no" }),
            r.leftovers,
            if r.clean { "" } else { " (unclean exit)" }
        );
    }
    s
}
