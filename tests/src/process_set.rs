//! [`ProcessSet`]: the pipeline processes of one run, spawned from the built binaries on one
//! mission and prefix, each line they print kept with the time it was read, stderr in a file
//! per process, exits noted, and stopped the way `launch.sh` stops them.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::ChildGuard;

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

/// The processes of a run (every instance, restarts included).
#[derive(Debug)]
pub struct ProcessSet {
    mission: PathBuf,
    prefix: String,
    dir: PathBuf,
    bin: PathBuf,
    extra: Vec<String>,
    /// Every instance spawned, in spawn order.
    pub procs: Vec<Proc>,
    lines: Arc<Mutex<Vec<Line>>>,
    /// The logger's output files, one per logger instance.
    pub logs: Vec<PathBuf>,
}

impl ProcessSet {
    /// A set running `bin/<name> --config mission --prefix prefix [extra...]`, its files in
    /// `dir`.
    pub fn new(mission: &Path, prefix: &str, dir: &Path, bin: &Path, extra: &[&str]) -> Self {
        Self {
            mission: mission.to_path_buf(),
            prefix: prefix.to_owned(),
            dir: dir.to_path_buf(),
            bin: bin.to_path_buf(),
            extra: extra.iter().map(|s| (*s).to_owned()).collect(),
            procs: Vec::new(),
            lines: Arc::new(Mutex::new(Vec::new())),
            logs: Vec::new(),
        }
    }

    /// Starts an instance of `name` (a logger writes `run-N.mcap` in the set's directory).
    pub fn spawn(&mut self, name: &str) -> std::io::Result<()> {
        self.spawn_with(name, &[])
    }

    /// [`ProcessSet::spawn`] with `args` after the set's own (`--take-over` for a link
    /// restarted as launch.sh restarts it).
    pub fn spawn_with(&mut self, name: &str, args: &[&str]) -> std::io::Result<()> {
        let mut cmd = Command::new(self.bin.join(name));
        // A group of its own: a Ctrl-C at the terminal reaches the driver, which stops its
        // flights in order, not every process at once.
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        cmd.arg("--config")
            .arg(&self.mission)
            .arg("--prefix")
            .arg(&self.prefix)
            .args(&self.extra)
            .args(args);
        if name == "logger" {
            let log = self.dir.join(format!("run-{}.mcap", self.logs.len() + 1));
            cmd.arg("--output").arg(&log);
            self.logs.push(log);
        }
        let n = self.procs.iter().filter(|p| p.name == name).count();
        let stderr = std::fs::File::create(self.dir.join(format!("{name}-{n}.stderr")))?;
        cmd.stderr(Stdio::from(stderr));
        let mut guard = ChildGuard::spawn(name, &mut cmd)?;
        if let Some(out) = guard.stdout_lines() {
            let lines = Arc::clone(&self.lines);
            let process = name.to_owned();
            std::thread::spawn(move || {
                for text in out.map_while(Result::ok) {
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

    /// Starts `name` again as a supervisor restarts it while the drone flies: the link with
    /// `--take-over` (no take-off, as launch.sh does), the planner with `--rejoin` (on along
    /// the path from where the payload is, not back to its start), the rest as they started.
    pub fn restart(&mut self, name: &str) -> std::io::Result<()> {
        let args: &[&str] = match name {
            "tello_link" => &["--take-over"],
            "mpc_planner" => &["--rejoin"],
            _ => &[],
        };
        self.spawn_with(name, args)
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

    /// Stops the running ones as `launch.sh` does: SIGINT in `order` (reverse start order),
    /// 3 s each, then SIGKILL. Whether all exited 0 in time.
    pub fn stop(&mut self, order: &[&str]) -> bool {
        let mut clean = true;
        for name in order {
            if let Some(p) = self.live(name) {
                p.guard.signal(libc::SIGCONT);
                p.guard.signal(libc::SIGINT);
                match p.guard.wait_timeout(Duration::from_secs(3)) {
                    Some(s) if s.success() => {
                        p.exited = Some((runtime::monotonic_ns(), s.to_string()))
                    }
                    _ => {
                        clean = false;
                        p.guard.kill();
                        p.exited = Some((runtime::monotonic_ns(), "killed at the stop".into()));
                    }
                }
            }
        }
        clean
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
