//! [`ProcessSet`]: the pipeline processes of one run, spawned from the built binaries on one
//! mission and prefix, each line they print kept with the time it was read (and, for a
//! terminal, echoed), stderr in a file per process or the terminal's, exits noted, and
//! stopped in order. The launcher's runs and the harness's are both made of one.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::child::ChildGuard;
use crate::LOGGER;

/// A line a process printed, when it was read (monotonic ns).
#[derive(Debug, Clone)]
pub struct Line {
    /// When it was read.
    pub at_ns: u64,
    /// Who printed it.
    pub process: String,
    /// The line.
    pub text: String,
}

/// One process of the set.
#[derive(Debug)]
pub struct Proc {
    /// Its binary's name.
    pub name: String,
    /// The child.
    pub guard: ChildGuard,
    /// When it exited (monotonic ns) and how, once it has.
    pub exited: Option<(u64, String)>,
}

/// Where the processes' output goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// Stdout kept as [`Line`]s, stderr in `<name>-<n>.stderr` in the set's directory
    /// (tests, experiment drivers).
    Files,
    /// As [`Output::Files`] for stdout, also echoed to this process's stdout (the logger's to
    /// stderr: its `log:` line would repeat the launcher's); stderr the terminal's.
    Terminal,
}

/// The processes of a run (every instance, restarts included).
#[derive(Debug)]
pub struct ProcessSet {
    mission: PathBuf,
    prefix: String,
    dir: PathBuf,
    bin: PathBuf,
    extra: Vec<String>,
    output: Output,
    log_stem: Option<String>,
    /// Flags for the logger alone (`--label`).
    logger_args: Vec<String>,
    /// The process given the terminal (`[launch] terminal`).
    terminal: Option<String>,
    /// Every instance spawned, in spawn order.
    pub procs: Vec<Proc>,
    lines: Arc<Mutex<Vec<Line>>>,
    /// The logger's output files, one per logger instance.
    pub logs: Vec<PathBuf>,
    /// When the latest logger was spawned (wall clock, to compare with its file's mtime).
    logger_spawned: Option<std::time::SystemTime>,
}

/// How one process ended at the stop ([`ProcessSet::stop_each`]).
#[derive(Debug, Clone)]
pub struct Stopped {
    /// Its name.
    pub name: String,
    /// From its SIGINT to its exit (or to the SIGKILL).
    pub took: Duration,
    /// Whether it exited 0 within the grace time (otherwise it exited non-zero, or was
    /// killed at the end of it).
    pub clean: bool,
}

/// How long a process has after its SIGINT before it is killed.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

impl ProcessSet {
    /// A set running `bin/<name> --config mission --prefix prefix [extra...]`, its files in
    /// `dir` ([`Output::Files`]; loggers write `run-N.mcap` there).
    pub fn new(mission: &Path, prefix: &str, dir: &Path, bin: &Path, extra: &[&str]) -> Self {
        Self {
            mission: mission.to_path_buf(),
            prefix: prefix.to_owned(),
            dir: dir.to_path_buf(),
            bin: bin.to_path_buf(),
            extra: extra.iter().map(|s| (*s).to_owned()).collect(),
            output: Output::Files,
            log_stem: None,
            logger_args: Vec::new(),
            terminal: None,
            procs: Vec::new(),
            lines: Arc::new(Mutex::new(Vec::new())),
            logs: Vec::new(),
            logger_spawned: None,
        }
    }

    /// Where the processes' output goes.
    pub fn with_output(mut self, output: Output) -> Self {
        self.output = output;
        self
    }

    /// The logger writes `<stem>.mcap` in the set's directory (a restarted one
    /// `<stem>-N.mcap`) instead of `run-N.mcap`.
    pub fn with_log_stem(mut self, stem: &str) -> Self {
        self.log_stem = Some(stem.to_owned());
        self
    }

    /// `name`, once started, has the terminal (its group is the foreground; see
    /// [`crate::terminal`]).
    pub fn with_terminal(mut self, name: Option<&str>) -> Self {
        self.terminal = name.map(str::to_owned);
        self
    }

    /// The logger gets `args` too (`--label 1.0`: the log is a dataset of that label).
    pub fn with_logger_args(mut self, args: &[&str]) -> Self {
        self.logger_args = args.iter().map(|s| (*s).to_owned()).collect();
        self
    }

    fn next_log(&self) -> PathBuf {
        let n = self.logs.len() + 1;
        let name = match (&self.log_stem, n) {
            (Some(stem), 1) => format!("{stem}.mcap"),
            (Some(stem), n) => format!("{stem}-{n}.mcap"),
            (None, n) => format!("run-{n}.mcap"),
        };
        self.dir.join(name)
    }

    /// Starts an instance of `name` (a logger writes `run-N.mcap` in the set's directory).
    pub fn spawn(&mut self, name: &str) -> std::io::Result<()> {
        self.spawn_with(name, &[])
    }

    /// [`ProcessSet::spawn`] with `args` after the set's own (`--take-over` for a link
    /// restarted as the launcher restarts it).
    pub fn spawn_with(&mut self, name: &str, args: &[&str]) -> std::io::Result<()> {
        let mut cmd = Command::new(self.bin.join(name));
        // A group of its own: a Ctrl-C at the terminal reaches the supervisor alone, which
        // stops the processes in order (the link lands first), not all at once.
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        cmd.arg("--config")
            .arg(&self.mission)
            .arg("--prefix")
            .arg(&self.prefix)
            .args(&self.extra)
            .args(args);
        if name == LOGGER {
            let log = self.next_log();
            cmd.arg("--output").arg(&log).args(&self.logger_args);
            self.logs.push(log);
            self.logger_spawned = Some(std::time::SystemTime::now());
        }
        if self.output == Output::Files {
            let n = self.procs.iter().filter(|p| p.name == name).count();
            let stderr = std::fs::File::create(self.dir.join(format!("{name}-{n}.stderr")))?;
            cmd.stderr(Stdio::from(stderr));
        }
        let mut guard = ChildGuard::spawn(name, &mut cmd)?;
        if self.terminal.as_deref() == Some(name) {
            // Its own group (process_group(0) above): the pid is the group's id.
            if let Err(e) = crate::terminal::give_to(guard.pid()) {
                eprintln!("launch: could not hand the terminal to {name}: {e}");
            }
        }
        if let Some(out) = guard.stdout_lines() {
            let lines = Arc::clone(&self.lines);
            let process = name.to_owned();
            let echo = self.output == Output::Terminal;
            std::thread::spawn(move || {
                for text in out.map_while(Result::ok) {
                    if echo {
                        echo_line(&process, &text);
                    }
                    if let Ok(mut l) = lines.lock() {
                        l.push(Line {
                            at_ns: runtime::monotonic_ns(),
                            process: process.clone(),
                            text,
                        });
                    }
                }
            });
        }
        self.procs.push(Proc {
            name: name.to_owned(),
            guard,
            exited: None,
        });
        Ok(())
    }

    /// Starts `name` again as `how` says (`[launch] restart`).
    pub fn restart(&mut self, name: &str, how: runtime::config::Restart) -> std::io::Result<()> {
        self.spawn_with(name, how.args())
    }

    /// The running instance of `name`.
    pub fn live(&mut self, name: &str) -> Option<&mut Proc> {
        self.procs
            .iter_mut()
            .rev()
            .find(|p| p.name == name && p.exited.is_none())
    }

    /// Notes every process that has exited since the last look.
    pub fn reap(&mut self) {
        for p in &mut self.procs {
            if p.exited.is_none() {
                if let Some(status) = p.guard.wait_timeout(Duration::ZERO) {
                    p.exited = Some((runtime::monotonic_ns(), status.to_string()));
                }
            }
        }
    }

    /// When `process` first printed a line containing `needle`.
    pub fn printed(&self, process: &str, needle: &str) -> Option<u64> {
        let lines = self.lines.lock().ok()?;
        lines
            .iter()
            .find(|l| l.process == process && l.text.contains(needle))
            .map(|l| l.at_ns)
    }

    /// Every line printed so far that `keep` selects, as `process: line`.
    pub fn lines_where(&self, keep: impl Fn(&Line) -> bool) -> Vec<String> {
        self.lines
            .lock()
            .map(|l| {
                l.iter()
                    .filter(|l| keep(l))
                    .map(|l| format!("{}: {}", l.process, l.text))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Stops the running ones as the launcher does: SIGINT in `order`, [`STOP_GRACE`] each,
    /// then SIGKILL. Whether all exited 0 in time.
    pub fn stop(&mut self, order: &[&str]) -> bool {
        self.stop_each(order, |_| {}).iter().all(|s| s.clean)
    }

    /// [`ProcessSet::stop`], telling `each` how every running process of `order` ended as it
    /// ends.
    pub fn stop_each(&mut self, order: &[&str], mut each: impl FnMut(&Stopped)) -> Vec<Stopped> {
        let mut stopped = Vec::new();
        for name in order {
            let Some(p) = self.live(name) else {
                continue;
            };
            let start = Instant::now();
            // SIGCONT first: a process a test (or the chaos run) stopped cannot exit.
            p.guard.signal(libc::SIGCONT);
            p.guard.signal(libc::SIGINT);
            let clean = match p.guard.wait_timeout(STOP_GRACE) {
                Some(s) => {
                    p.exited = Some((runtime::monotonic_ns(), s.to_string()));
                    s.success()
                }
                None => {
                    p.guard.kill();
                    p.exited = Some((runtime::monotonic_ns(), KILLED_AT_STOP.into()));
                    false
                }
            };
            let s = Stopped {
                name: (*name).to_owned(),
                took: start.elapsed(),
                clean,
            };
            each(&s);
            stopped.push(s);
        }
        stopped
    }

    /// Waits until the latest logger has subscribed to every topic: its log file appears,
    /// renamed from `.part`. A lockstep flight can be over before a loaded machine has
    /// started the logger; a fixed sleep then loses the log. A file of that name from before
    /// the logger started (a directory used again) does not count. False if the logger died
    /// or `timeout` passed first.
    pub fn wait_for_log(&mut self, timeout: Duration) -> bool {
        let (Some(log), Some(spawned)) = (self.logs.last().cloned(), self.logger_spawned) else {
            return false;
        };
        let started = Instant::now();
        let written =
            |m: std::fs::Metadata| m.len() > 0 && m.modified().is_ok_and(|t| t >= spawned);
        while !std::fs::metadata(&log).is_ok_and(written) {
            self.reap();
            if self.live(LOGGER).is_none() || started.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        true
    }

    /// Every instance that did not exit 0, as `name (how)`.
    pub fn failures(&self) -> Vec<String> {
        self.procs
            .iter()
            .filter_map(|p| {
                let (_, how) = p.exited.as_ref()?;
                (!is_clean_exit(how)).then(|| format!("{} ({how})", p.name))
            })
            .collect()
    }

    /// Resident memory of the running instance of `name`, in KiB (from /proc).
    pub fn rss_kib(&mut self, name: &str) -> Option<u64> {
        let pid = self.live(name)?.guard.pid();
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
    }
}

/// How a process that ignored its SIGINT is noted.
pub const KILLED_AT_STOP: &str = "killed at the stop";

/// How `ExitStatus` shows a clean exit.
const EXITED_0: &str = "exit status: 0";

/// Whether an instance's `exited` note (`ExitStatus` shown) is a clean exit.
pub fn is_clean_exit(how: &str) -> bool {
    how == EXITED_0
}

/// Echoes a process's line to this process's stdout (the logger's to stderr).
fn echo_line(process: &str, text: &str) {
    // A closed terminal is no reason to stop reading: the line is kept all the same.
    let _ = if process == LOGGER {
        writeln!(std::io::stderr().lock(), "{text}")
    } else {
        writeln!(std::io::stdout().lock(), "{text}")
    };
}
