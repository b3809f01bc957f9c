//! Support for tests that run real processes: a guard that never leaves a child behind,
//! unique iceoryx2 prefixes, a check that no shared-memory file of a prefix is left, and the
//! location of the workspace's binaries.
//!
//! The end-to-end tests in this package's `tests/` spawn the real process binaries; they are
//! built by `cargo build --workspace --bins` (which `scripts/test.sh` runs first).
// Test support: a fault scenario or a soak phase reads as one run (the workspace's
// too_many_lines is for the pipeline's code).
#![allow(clippy::too_many_lines)]
#![warn(missing_docs)]

pub mod bootstrap;
pub mod calibrate;
pub mod chaos;
pub mod chaos_check;
pub mod faults;
pub mod flight;
pub mod interrupt;
pub mod latent_information;
pub mod mission_patch;
pub mod mutate;
pub mod pickup;
pub mod pickup_report;
pub mod runs_file;
pub mod soak;
pub mod split_run;
pub mod sweep;
pub mod sweep_report;
pub mod table1;
pub mod table1_report;
pub mod two_hosts;
pub mod wake_latency;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

pub use launch::child::{descendants, ChildGuard};
/// The launcher's process set, which the harness's runs use as `launch` does.
pub use launch::process_set;

/// Why a harness run (fault matrix, soak) could not be carried out: not a finding about the
/// system under test, which the run's report holds.
#[derive(Debug)]
pub struct HarnessError(pub String);

impl std::fmt::Display for HarnessError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for HarnessError {}

/// A unique iceoryx2 prefix for one test: the test's tag, the process id and a counter.
pub fn unique_prefix(tag: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let tag: String = tag
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .take(16)
        .collect();
    format!("lft_{tag}_{}_{n}_", std::process::id())
}

/// Files of `prefix` that iceoryx2 left in shared memory and its runtime directory.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = [
        "/dev/shm",
        "/tmp/iceoryx2",
        "/tmp/iceoryx2/nodes",
        "/tmp/iceoryx2/services",
    ]
    .map(PathBuf::from)
    .into();
    // Each node's own directory (named for its id) too.
    if let Ok(nodes) = std::fs::read_dir("/tmp/iceoryx2/nodes") {
        dirs.extend(
            nodes
                .flatten()
                .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
                .map(|e| e.path()),
        );
    }
    let mut found = Vec::new();
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                found.push(e.path());
            }
        }
    }
    found
}

/// Waits up to `timeout` for iceoryx2 to remove every file of `prefix`; returns what is
/// still there.
pub fn wait_for_no_leftovers(prefix: &str, timeout: Duration) -> Vec<PathBuf> {
    let start = Instant::now();
    loop {
        let left = leftovers(prefix);
        if left.is_empty() || start.elapsed() >= timeout {
            return left;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Closes the prefix's iceoryx2 domain (no node may be alive) and asserts that no file of it
/// is left: every test that opens a bus ends with this.
pub fn assert_domain_closes(prefix: &str) {
    let cfg = runtime::BusConfig::with_prefix(prefix);
    match runtime::close_domain(&cfg) {
        Ok(runtime::DomainClose::Closed { .. }) => {}
        other => panic!("domain {prefix} did not close: {other:?}"),
    }
    let left = wait_for_no_leftovers(prefix, Duration::from_secs(2));
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// Owns a test's iceoryx2 prefix: when dropped — also when the test panics — it closes the
/// domain and removes whatever file of the prefix is still left (the test owns the prefix,
/// so nothing else can be using it), so a failing test leaves nothing behind either.
#[derive(Debug)]
pub struct DomainGuard {
    prefix: String,
}

impl DomainGuard {
    /// A fresh unique prefix for test `tag`, cleaned up on drop.
    pub fn new(tag: &str) -> Self {
        Self {
            prefix: unique_prefix(tag),
        }
    }

    /// The prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }
}

impl Drop for DomainGuard {
    fn drop(&mut self) {
        let _ = runtime::close_domain(&runtime::BusConfig::with_prefix(&self.prefix));
        for path in leftovers(&self.prefix) {
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// The directory of the workspace's built binaries (next to the running test's `deps/`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir
}

/// Path of workspace binary `name`; panics with the command to build it when missing
/// (tests only).
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --workspace --bins` first (scripts/test.sh does)",
        path.display()
    );
    path
}

/// The workspace root (where `config/` lives).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Reads lines from `lines` until one satisfies `pred` (returned), the stream ends or
/// `timeout` passes (then `None`). The reader blocks, so the timeout is checked between
/// lines; use for children that print regularly or exit.
pub fn wait_for_line(
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
    timeout: Duration,
    pred: impl Fn(&str) -> bool,
) -> Option<String> {
    let start = Instant::now();
    for line in lines.by_ref() {
        let Ok(line) = line else {
            return None;
        };
        if pred(&line) {
            return Some(line);
        }
        if start.elapsed() > timeout {
            return None;
        }
    }
    None
}

/// A loopback UDP port that was free a moment ago (bound, read, released), for a test's own
/// emulated drone and link.
pub fn free_udp_port() -> Result<u16, HarnessError> {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .map_err(|e| HarnessError(format!("finding a free UDP port: {e}")))
}

/// A loopback TCP port that was free a moment ago (bound, read, released), for a test's own
/// tunnel.
pub fn free_tcp_port() -> Result<u16, HarnessError> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .map_err(|e| HarnessError(format!("finding a free TCP port: {e}")))
}

/// A directory removed with everything in it when dropped (kept, and its path printed,
/// when `LFT_KEEP_TEST_DIRS` is set: a failed run's logs and process output to read).
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// Creates a fresh directory under the system temp dir.
    pub fn new(tag: &str) -> std::io::Result<Self> {
        let dir = std::env::temp_dir().join(unique_prefix(tag));
        std::fs::create_dir_all(&dir)?;
        Ok(Self(dir))
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("LFT_KEEP_TEST_DIRS").is_some() {
            eprintln!("kept {}", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes a mission file into `dir` whose `[bus]` uses the workspace's iceoryx2 config, with
/// `extra` appended (the sections a test needs); returns its path.
pub fn write_mission(dir: &Path, prefix: &str, extra: &str) -> std::io::Result<PathBuf> {
    let iox = workspace_root().join("config/iceoryx2.toml");
    let text = format!(
        "[launch]\nprocesses = []\nseed = 7\n\n[bus]\nprefix = \"{prefix}\"\niceoryx2_config = \"{}\"\n\n{extra}\n",
        iox.display()
    );
    let path = dir.join("mission.toml");
    std::fs::write(&path, text)?;
    Ok(path)
}

/// `sim_world collect` at a test's size: `episodes` episodes of `ticks` ticks per string
/// length, written into `dir/data`; returns the 18 cm and 30 cm datasets (seed 7, the seed
/// [`write_mission`] sets).
pub fn collect_datasets(
    dir: &Path,
    episodes: u32,
    ticks: u32,
) -> Result<[PathBuf; 2], HarnessError> {
    let fail = |what: &str, e: &dyn std::fmt::Display| HarnessError(format!("{what}: {e}"));
    let mission = write_mission(
        dir,
        &unique_prefix("collect"),
        "[sim_world]\nduration_s = 1.0\n",
    )
    .map_err(|e| fail("writing the collect mission", &e))?;
    let out = Command::new(bin("sim_world"))
        .arg("--config")
        .arg(&mission)
        .arg("collect")
        .args(["--episodes", &episodes.to_string()])
        .args(["--ticks", &ticks.to_string()])
        .arg("--quiet")
        .arg("--out-dir")
        .arg(dir.join("data"))
        .output()
        .map_err(|e| fail("running sim_world collect", &e))?;
    if !out.status.success() {
        return Err(fail(
            "sim_world collect",
            &String::from_utf8_lossy(&out.stderr),
        ));
    }
    Ok(["18cm", "30cm"].map(|l| dir.join(format!("data/collect-{l}-seed7.mcap"))))
}

/// Collects two small datasets and trains a small latent model (5 members of 96 × 96, 30
/// epochs: seconds, not minutes) into `dir/models/latent.safetensors`, for tests that fly
/// the latent controller without the mission's full model.
pub fn small_model(dir: &Path) -> Result<PathBuf, HarnessError> {
    let [short, long] = collect_datasets(dir, 12, 120)?;
    let model = dir.join("models/latent.safetensors");
    let out = Command::new(bin("train"))
        .arg("--data")
        .arg(short)
        .arg("--data")
        .arg(long)
        .arg("--out")
        .arg(&model)
        .args([
            "--members",
            "5",
            "--hidden",
            "96,96",
            "--epochs",
            "30",
            "--quiet",
        ])
        .output()
        .map_err(|e| HarnessError(format!("running train: {e}")))?;
    if !out.status.success() {
        return Err(HarnessError(format!(
            "train: {}",
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(model)
}
