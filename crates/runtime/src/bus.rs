//! [`Bus`]: one process's iceoryx2 node under a configurable service-name prefix, the factory
//! of its typed ports, and dead-node detection with stale-resource cleanup.

use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;
use serde::Deserialize;
use shared_types::{Topic, WireMessage};

use crate::error::{ipc, BusError};
use crate::publisher::Publisher;
use crate::subscriber::Subscriber;

/// Where and how the processes of one run meet.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// Prefix of every iceoryx2 file of this run; processes with different prefixes never see
    /// each other (each test uses its own).
    pub prefix: String,
    /// iceoryx2 config file, relative to the mission file; iceoryx2's defaults when absent.
    #[serde(default)]
    pub iceoryx2_config: Option<PathBuf>,
}

impl BusConfig {
    /// A bus with this prefix and iceoryx2's default settings.
    pub fn with_prefix(prefix: impl Into<String>) -> Self {
        Self {
            prefix: prefix.into(),
            iceoryx2_config: None,
        }
    }
}

/// A node that died without cleaning up, found and cleaned by [`Bus::cleanup_dead_nodes`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeadNode {
    /// The dead node's name ("" if it had none).
    pub name: String,
    /// Whether its stale resources were removed (false: another process is doing it, or
    /// permissions forbid it).
    pub cleaned: bool,
}

/// What [`close_domain`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DomainClose {
    /// No node was alive; dead nodes were cleaned and the domain's last file removed.
    Closed {
        /// Dead nodes that were cleaned on the way.
        dead_cleaned: usize,
    },
    /// These nodes are still alive; nothing was removed.
    InUse(Vec<String>),
}

/// Removes every trace of the prefix's domain once no node of it is alive: the stale
/// resources of dead nodes, and the node-counter segment iceoryx2 keeps per domain (it
/// survives its last node by design). Run at the end of a run or test.
pub fn close_domain(cfg: &BusConfig) -> Result<DomainClose, BusError> {
    let config = iceoryx2_config(cfg)?;
    // Before the dead nodes' cleanup opens them: it would wait forever on one.
    remove_unsized_segments(&config);
    let mut alive = Vec::new();
    let mut dead_cleaned = 0;
    Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Alive(view) => alive.push(
                view.details()
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_default(),
            ),
            NodeState::Dead(view) => {
                dead_cleaned += usize::from(
                    view.blocking_remove_stale_resources(Duration::from_millis(100))
                        .is_ok(),
                );
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => alive.push(String::new()),
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::NodeList { source: ipc(e) })?;
    if !alive.is_empty() {
        return Ok(DomainClose::InUse(alive));
    }
    // SAFETY: no node of this domain is alive (checked just above), which is the function's
    // requirement; a process that opens the domain right now recreates the segment.
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) }
        .map_err(|e| BusError::NodeList { source: ipc(e) })?;
    remove_debris(&config);
    crate::send_ledger::remove_ledgers(&cfg.prefix);
    Ok(DomainClose::Closed { dead_cleaned })
}

/// Where POSIX shared memory segments are (iceoryx2's `shm_open` names on Linux).
const SHM_DIR: &str = "/dev/shm";

/// How long a shared memory segment may stay without a size before it counts as abandoned:
/// its creator sizes it right after creating it, within microseconds.
const SIZING_GRACE: Duration = Duration::from_millis(50);

/// Removes the prefix's shared memory segments that have no size and keep none past
/// [`SIZING_GRACE`]: their creator was killed between creating and sizing them. iceoryx2
/// 0.10 waits without end to open such a segment (its open loop checks the timeout in every
/// other case), so the dead nodes' cleanup would hang on it; a segment of no size holds
/// nothing.
fn remove_unsized_segments(config: &Config) {
    use std::os::unix::ffi::OsStrExt;
    let prefix = config.global.prefix.as_bytes();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return;
    };
    let unsized_for = |path: &std::path::Path, grace: Duration| {
        let Ok(m) = std::fs::metadata(path) else {
            return false;
        };
        if m.len() != 0 {
            return false;
        }
        let age = m.modified().ok().and_then(|t| t.elapsed().ok());
        if let Some(wait) = age.and_then(|a| grace.checked_sub(a)) {
            std::thread::sleep(wait);
        }
        std::fs::metadata(path).is_ok_and(|m| m.len() == 0)
    };
    for e in entries.flatten() {
        if e.file_name().as_bytes().starts_with(prefix) && unsized_for(&e.path(), SIZING_GRACE) {
            tracing::debug!(segment = %e.path().display(), "removing an unsized segment");
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Removes the domain's files left in the node and service directories and its shared
/// memory segments. A process killed
/// while iceoryx2 was creating its node or a service leaves a monitor token without the
/// details that make the node listable, or a service's static config without its dynamic
/// part, which no dead-node cleanup finds; with no node of the domain alive, anything of
/// its prefix still there is such debris.
fn remove_debris(config: &Config) {
    use std::os::unix::ffi::OsStrExt;
    let os = |b: &[u8]| std::path::Path::new(std::ffi::OsStr::from_bytes(b)).to_path_buf();
    let root = os(config.global.root_path().as_bytes());
    let prefix = config.global.prefix.as_bytes();
    let dirs = [
        root.join(os(config.global.node.directory.as_bytes())),
        root.join(os(config.global.service.directory.as_bytes())),
        std::path::PathBuf::from(SHM_DIR),
    ];
    for dir in dirs {
        remove_prefixed(&dir, prefix);
    }
    // Each node keeps its files in a directory of its own, named for its id: a node killed
    // while it was being created leaves them there, found by no dead-node cleanup.
    let nodes = root.join(os(config.global.node.directory.as_bytes()));
    for e in std::fs::read_dir(&nodes).into_iter().flatten().flatten() {
        if e.file_type().is_ok_and(|t| t.is_dir()) && remove_prefixed(&e.path(), prefix) {
            // Only if nothing of another domain is left in it.
            let _ = std::fs::remove_dir(e.path());
        }
    }
}

/// Removes the files of `dir` whose names start with `prefix`; whether any was there.
fn remove_prefixed(dir: &std::path::Path, prefix: &[u8]) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let mut any = false;
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if e.file_name().as_bytes().starts_with(prefix) && e.file_type().is_ok_and(|t| t.is_file())
        {
            any = true;
            if let Err(err) = std::fs::remove_file(e.path()) {
                tracing::warn!(file = %e.path().display(), "removing iceoryx2 debris: {err}");
            }
        }
    }
    any
}

pub(crate) fn iceoryx2_config(cfg: &BusConfig) -> Result<Config, BusError> {
    let mut config = match &cfg.iceoryx2_config {
        Some(path) => {
            let file = FilePath::new(path.as_os_str().as_encoded_bytes()).map_err(|e| {
                BusError::Iceoryx2Config {
                    path: path.clone(),
                    source: format!("not a valid path: {e:?}").into(),
                }
            })?;
            Config::from_file(&file).map_err(|e| BusError::Iceoryx2Config {
                path: path.clone(),
                source: ipc(e),
            })?
        }
        None => Config::default(),
    };
    let prefix_ok = !cfg.prefix.is_empty()
        && cfg
            .prefix
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    let prefix = FileName::new(cfg.prefix.as_bytes())
        .ok()
        .filter(|_| prefix_ok);
    config.global.prefix = prefix.ok_or_else(|| BusError::InvalidPrefix {
        prefix: cfg.prefix.clone(),
    })?;
    Ok(config)
}

/// One process's connection to the bus.
pub struct Bus {
    node: Node<ipc::Service>,
    config: Config,
    name: String,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("name", &self.name)
            .field("prefix", &self.config.global.prefix)
            .finish()
    }
}

impl Bus {
    /// Opens a node named `node_name` under the configured prefix.
    ///
    /// iceoryx2's own signal handling is disabled: [`crate::Shutdown`] owns SIGINT/SIGTERM
    /// (the two conflict, see DESIGN.md §2).
    pub fn open(cfg: &BusConfig, node_name: &str) -> Result<Self, BusError> {
        let config = iceoryx2_config(cfg)?;
        let name = NodeName::new(node_name).map_err(|_| BusError::InvalidNodeName {
            name: node_name.to_owned(),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| BusError::Node {
                name: node_name.to_owned(),
                source: ipc(e),
            })?;
        restrict_shared_memory(&cfg.prefix);
        Ok(Self {
            node,
            config,
            name: node_name.to_owned(),
        })
    }

    /// The node's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The service-name prefix.
    pub fn prefix(&self) -> String {
        self.config.global.prefix.to_string()
    }

    pub(crate) fn config(&self) -> &Config {
        &self.config
    }

    pub(crate) fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// A publisher on `topic`; sending also wakes the topic's subscribers.
    pub fn publisher<T: WireMessage>(&self, topic: Topic<T>) -> Result<Publisher<T>, BusError> {
        Publisher::create(self, topic)
    }

    /// A subscriber on `topic` with a receive buffer of `buffer` messages (at most
    /// [`shared_types::topics::MAX_SUBSCRIBER_BUFFER`]); when it overflows the oldest message
    /// is dropped and counted, the publisher is never blocked.
    pub fn subscriber<T: WireMessage>(
        &self,
        topic: Topic<T>,
        buffer: usize,
    ) -> Result<Subscriber<T>, BusError> {
        Subscriber::create(self, topic, buffer)
    }

    /// Finds nodes of this prefix whose process died, removes their stale resources (so their
    /// ports vanish from every service and a restarted process connects cleanly) and returns
    /// them.
    pub fn cleanup_dead_nodes(&self) -> Result<Vec<DeadNode>, BusError> {
        self.cleanup_dead_nodes_except("")
    }

    /// [`Bus::cleanup_dead_nodes`], leaving the dead nodes whose name ends with `suffix`
    /// (all are cleaned with an empty one) to someone else.
    pub fn cleanup_dead_nodes_except(&self, suffix: &str) -> Result<Vec<DeadNode>, BusError> {
        let mut dead = Vec::new();
        Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state {
                let name = view
                    .details()
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_default();
                if !suffix.is_empty() && name.ends_with(suffix) {
                    return CallbackProgression::Continue;
                }
                let cleaned = view
                    .blocking_remove_stale_resources(Duration::from_millis(100))
                    .is_ok();
                dead.push(DeadNode { name, cleaned });
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::NodeList { source: ipc(e) })?;
        Ok(dead)
    }

    /// Names of the live nodes under this prefix (this one included).
    pub fn alive_nodes(&self) -> Result<Vec<String>, BusError> {
        let mut alive = Vec::new();
        Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Alive(view) = state {
                if let Some(d) = view.details() {
                    alive.push(d.name().to_string());
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::NodeList { source: ipc(e) })?;
        Ok(alive)
    }
}

/// iceoryx2 0.10 creates the per-prefix node-counter segment (`…global_mgmt` in /dev/shm)
/// readable and writable by everyone; every other file of a run is owner-only already.
/// Make this one owner-only too (ours only: a file of another user is left alone), so no
/// other local user can tamper with the run's bookkeeping.
fn restrict_shared_memory(prefix: &str) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    // SAFETY: geteuid has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(prefix) && name.ends_with(".global_mgmt")) {
            continue;
        }
        let Ok(meta) = e.metadata() else { continue };
        if meta.uid() == uid && meta.permissions().mode() & 0o077 != 0 {
            let _ = std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}
