//! The mcap dataset reader (flight logs into training episodes): a dataset or an error naming
//! the file.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match train::dataset::parse(Path::new("fuzz.mcap"), data, None) {
        Ok(d) => assert!(d.episodes.iter().all(|e| e.len() > 1)),
        Err(e) => assert!(format!("{e:#}").contains("fuzz.mcap"), "{e:#}"),
    }
});
