//! What the writer leaves on disk.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::os::unix::fs::PermissionsExt;

use flight_log::LogWriter;

#[test]
fn a_log_is_owner_only_and_never_replaces_an_existing_file() {
    let dir = harness::TempDir::new("log_perm").unwrap();
    let path = dir.path().join("run.mcap");
    let log = LogWriter::create(&path, 3).unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "{mode:o}");
    log.finish().unwrap();
    let Err(err) = LogWriter::create(&path, 3) else {
        panic!("an existing log was overwritten");
    };
    let err = err.to_string();
    assert!(err.contains("run.mcap"), "{err}");
}
