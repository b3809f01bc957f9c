//! [`ChildGuard`]: a child process that never outlives its owner (killed and reaped on
//! drop), with the signals a supervisor sends it.

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A child process that is killed (SIGKILL) and reaped when the guard drops, so that no
/// run or test leaves a process behind, even when it panics.
#[derive(Debug)]
pub struct ChildGuard {
    child: Option<Child>,
    name: String,
    /// Leads a process group of its own, killed with it (a script and what it started).
    group: bool,
}

impl ChildGuard {
    /// Spawns `cmd` with stdout piped (read it with [`ChildGuard::stdout_lines`]).
    pub fn spawn(name: &str, cmd: &mut Command) -> std::io::Result<Self> {
        let child = cmd.stdout(Stdio::piped()).spawn()?;
        Ok(Self {
            child: Some(child),
            name: name.to_owned(),
            group: false,
        })
    }

    /// Spawns `cmd` (its stdio as the caller set it) as the leader of a new process group,
    /// which [`ChildGuard::kill`] and the drop kill whole: a script such as launch.sh (and the launcher it execs) never
    /// leaves the processes it started behind.
    pub fn spawn_group(name: &str, cmd: &mut Command) -> std::io::Result<Self> {
        use std::os::unix::process::CommandExt;
        let child = cmd.process_group(0).spawn()?;
        Ok(Self {
            child: Some(child),
            name: name.to_owned(),
            group: true,
        })
    }

    /// Process id.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map(|c| c.id() as i32).unwrap_or(-1)
    }

    /// The name given at spawn.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Takes the child's stdout as a line reader.
    pub fn stdout_lines(&mut self) -> Option<std::io::Lines<BufReader<ChildStdout>>> {
        let out = self.child.as_mut()?.stdout.take()?;
        Some(BufReader::new(out).lines())
    }

    /// Takes the child's stdin (if it was piped), to write to it.
    pub fn stdin(&mut self) -> Option<std::process::ChildStdin> {
        self.child.as_mut()?.stdin.take()
    }

    /// Sends `signal` (e.g. `libc::SIGINT`).
    pub fn signal(&self, signal: i32) {
        if let Some(c) = &self.child {
            // SAFETY: kill(2) on our own child's pid; the child is not reaped yet, so the
            // pid cannot have been reused.
            unsafe { libc::kill(c.id() as i32, signal) };
        }
    }

    /// Sends `signal` to the process group the child leads ([`ChildGuard::spawn_group`]), as
    /// a terminal sends Ctrl-C to its foreground job.
    pub fn signal_group(&self, signal: i32) {
        if let (Some(c), true) = (&self.child, self.group) {
            // SAFETY: kill(2) on the group our unreaped child leads.
            unsafe { libc::kill(-(c.id() as i32), signal) };
        }
    }

    /// SIGKILL (for [`ChildGuard::spawn_group`] the whole group and every descendant, which
    /// may live in sessions or process groups of their own, as the launcher's processes do) and reap.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            if self.group {
                let pid = c.id() as i32;
                // Stopped first, so that it starts nothing new while its tree is read.
                // SAFETY: kill(2) on our unreaped child, then on the group it leads.
                unsafe { libc::kill(pid, libc::SIGSTOP) };
                let tree = descendants(pid);
                unsafe { libc::kill(-pid, libc::SIGKILL) };
                for d in tree {
                    // SAFETY: pids read a moment ago as our child's descendants; a
                    // descendant is not reaped before its parent waits, and its parent
                    // is stopped or dead (then the pid is init's to reap).
                    unsafe { libc::kill(d, libc::SIGKILL) };
                }
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Waits up to `timeout` for the child to exit; `None` if it is still running.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            let c = self.child.as_mut()?;
            match c.try_wait() {
                Ok(Some(status)) => {
                    self.child = None;
                    return Some(status);
                }
                Ok(None) if start.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                _ => return None,
            }
        }
    }
}

/// Every live descendant of `pid` (children, their children, ...), read from `/proc`.
pub fn descendants(pid: i32) -> Vec<i32> {
    let parents: Vec<(i32, i32)> = std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p: i32 = e.file_name().to_str()?.parse().ok()?;
            let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
            // `pid (comm) state ppid ...`: comm may hold spaces and parentheses.
            let ppid = stat
                .rsplit_once(')')?
                .1
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()?;
            Some((p, ppid))
        })
        .collect();
    let mut out = vec![];
    let mut frontier = vec![pid];
    while let Some(p) = frontier.pop() {
        for &(c, _) in parents.iter().filter(|(_, pp)| *pp == p) {
            out.push(c);
            frontier.push(c);
        }
    }
    out
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}
