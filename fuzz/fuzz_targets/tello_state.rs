//! Tello state packets (UDP 8890, from anything on the network): a state or an error. A
//! parsed state formats to a packet that parses, and formatting is then stable (the packet
//! has two decimals where the input may have had more).
#![no_main]

use libfuzzer_sys::fuzz_target;
use tello_protocol::TelloState;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = TelloState::parse(data) {
        let text = s.to_string();
        let again = TelloState::parse(text.as_bytes())
            .unwrap_or_else(|e| panic!("{text:?} (from {data:?}) does not parse: {e}"));
        assert_eq!(again.to_string(), text, "{data:?}");
    }
});
