//! The Tello command and reply texts: the emulator parses commands, the link parses replies.
//! Errors or values; a parsed command formats back to itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tello_protocol::{reply_fits, Command, Query, Reply};

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = Command::parse(data) {
        assert_eq!(Command::parse(c.to_string().as_bytes()), Ok(c), "{data:?}");
    }
    let r = Reply::parse(data);
    let _ = r.number();
    for c in [
        Command::Sdk,
        Command::Takeoff,
        Command::Land,
        Command::Read(Query::Battery),
        Command::Read(Query::Height),
    ] {
        let _ = reply_fits(&c, &r);
    }
});
