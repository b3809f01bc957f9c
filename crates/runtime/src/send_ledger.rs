//! [`SendLedger`]: every publisher instance's count of sent messages, in a small file of the
//! run's prefix that outlives the process.
//!
//! Sequence gaps show loss only for a publisher the recorder heard from at least once. An
//! instance that started and died while the logger could not read (stopped, or restarting)
//! leaves no gap anywhere: iceoryx2 reclaims a dead publisher's samples, and its successor
//! starts again at sequence 0. The ledger is the publisher's own word on what it sent, so the
//! logger can count what no sequence number shows. One file per instance (no locking), in
//! /dev/shm beside iceoryx2's own files, removed with the domain ([`crate::close_domain`]).

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// Where the ledgers live (tmpfs: a write is a memory copy).
const DIR: &str = "/dev/shm";
/// Between the prefix and the topic in a ledger's file name.
const MARK: &str = "lf_ledger.";
/// Bytes of one record: sent (u64), last send (u64, monotonic ns), created (u64, monotonic
/// ns), pid (u32), all little-endian. The first 16 bytes change per send, in one write.
const RECORD_BYTES: usize = 28;

/// One publisher instance as its ledger file tells it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LedgerRecord {
    /// The topic's service name.
    pub topic: String,
    /// The publisher's iceoryx2 id (what a subscriber sees as the sample's origin).
    pub publisher: u128,
    /// The process that owned it.
    pub pid: u32,
    /// Messages it sent.
    pub sent: u64,
    /// When it was created, monotonic ns.
    pub created_ns: u64,
    /// When it last sent, monotonic ns (its creation when it never sent).
    pub last_send_ns: u64,
}

impl LedgerRecord {
    /// Whether its process still runs (a zombie counts as running: it is not reaped yet).
    pub fn process_alive(&self) -> bool {
        Path::new(&format!("/proc/{}", self.pid)).exists()
    }
}

/// A publisher's own ledger file, written after every send.
#[derive(Debug)]
pub struct SendLedger {
    file: File,
    failed: bool,
}

impl SendLedger {
    /// Creates the ledger of publisher `publisher` on `topic` under `prefix`.
    pub fn create(prefix: &str, topic: &str, publisher: u128) -> std::io::Result<Self> {
        let pid = std::process::id();
        let path = Path::new(DIR).join(format!(
            "{prefix}{MARK}{}.{pid}.{publisher:032x}",
            topic.replace('/', ".")
        ));
        let file = {
            use std::os::unix::fs::OpenOptionsExt;
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&path)?
        };
        let now = crate::monotonic_ns();
        let mut record = [0u8; RECORD_BYTES];
        record[8..16].copy_from_slice(&now.to_le_bytes());
        record[16..24].copy_from_slice(&now.to_le_bytes());
        record[24..28].copy_from_slice(&pid.to_le_bytes());
        file.write_all_at(&record, 0)?;
        Ok(Self {
            file,
            failed: false,
        })
    }

    /// Records that `sent` messages have been sent so far. No allocation; a failed write is
    /// reported once and never fails the send (the ledger serves the accounting, not the
    /// flight).
    pub fn record(&mut self, sent: u64) {
        let mut head = [0u8; 16];
        head[..8].copy_from_slice(&sent.to_le_bytes());
        head[8..].copy_from_slice(&crate::monotonic_ns().to_le_bytes());
        if let Err(e) = self.file.write_all_at(&head, 0) {
            if !self.failed {
                tracing::warn!("writing the send ledger: {e}; loss of this publisher is counted from gaps only");
                self.failed = true;
            }
        }
    }
}

/// The ledger files of `prefix`.
fn files(prefix: &str) -> Vec<(PathBuf, String)> {
    let start = format!("{prefix}{MARK}");
    let Ok(entries) = std::fs::read_dir(DIR) else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let rest = name.strip_prefix(&start)?.to_owned();
            Some((e.path(), rest))
        })
        .collect()
}

/// Every publisher instance of `prefix` that has a ledger (a file that cannot be read or
/// parsed is skipped: it is being created, or is not ours).
pub fn read_ledgers(prefix: &str) -> Vec<LedgerRecord> {
    files(prefix)
        .into_iter()
        .filter_map(|(path, rest)| parse(&path, &rest))
        .collect()
}

fn parse(path: &Path, rest: &str) -> Option<LedgerRecord> {
    // <topic with '.' for '/'>.<pid>.<publisher id, 32 hex digits>
    let (head, id) = rest.rsplit_once('.')?;
    let (topic, _pid) = head.rsplit_once('.')?;
    let publisher = u128::from_str_radix(id, 16).ok()?;
    let mut record = [0u8; RECORD_BYTES];
    File::open(path).ok()?.read_exact_at(&mut record, 0).ok()?;
    let u64_at = |i: usize| Some(u64::from_le_bytes(record[i..i + 8].try_into().ok()?));
    Some(LedgerRecord {
        topic: topic.replace('.', "/"),
        publisher,
        pid: u32::from_le_bytes(record[24..28].try_into().ok()?),
        sent: u64_at(0)?,
        last_send_ns: u64_at(8)?,
        created_ns: u64_at(16)?,
    })
}

/// Removes every ledger file of `prefix`; returns how many.
pub(crate) fn remove_ledgers(prefix: &str) -> usize {
    files(prefix)
        .into_iter()
        .filter(|(path, _)| std::fs::remove_file(path).is_ok())
        .count()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_ledger_reads_back_what_its_publisher_recorded_and_is_removed_with_its_prefix() {
        let prefix = format!("ledger_unit_{}_", std::process::id());
        let mut a = SendLedger::create(&prefix, "latent_flight/velocity_command", 7).unwrap();
        let _b = SendLedger::create(&prefix, "latent_flight/health", u128::MAX).unwrap();
        a.record(41);
        a.record(42);
        let mut all = read_ledgers(&prefix);
        all.sort_by_key(|r| r.publisher);
        assert_eq!(all.len(), 2);
        assert_eq!(all[0].topic, "latent_flight/velocity_command");
        assert_eq!((all[0].publisher, all[0].sent), (7, 42));
        assert!(all[0].last_send_ns >= all[0].created_ns);
        assert_eq!((all[1].publisher, all[1].sent), (u128::MAX, 0));
        assert_eq!(all[1].pid, std::process::id());
        assert!(all[1].process_alive());
        // Another prefix that starts with this one's text is not this domain's.
        assert!(read_ledgers(&format!("{prefix}x")).is_empty());
        assert_eq!(remove_ledgers(&prefix), 2);
        assert!(read_ledgers(&prefix).is_empty());
    }
}
