//! Mission files: a mission or an error naming the file, also for its typed sections.
#![no_main]

use std::path::PathBuf;

use libfuzzer_sys::fuzz_target;
use runtime::config::MissionFile;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data).into_owned();
    match MissionFile::parse(PathBuf::from("fuzz.toml"), text) {
        Ok(m) => {
            for r in [
                m.clock().map(|_| ()),
                m.bus().map(|_| ()),
                m.launch().map(|_| ()),
            ] {
                if let Err(e) = r {
                    assert!(e.to_string().contains("fuzz.toml"), "{e}");
                }
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.toml"), "{e}"),
    }
});
