//! [`Input`]: what the reader threads hand the node: keys from the terminal, events from the
//! gamepad. Each reader sends with the arrival time (monotonic ns) over one channel.

use std::io::Read;

use crossbeam_channel::Sender;

use crate::gamepad::{GamepadConfig, JsEvent};
use crate::keys::{Key, KeyDecoder};

/// One input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A key.
    Key(Key),
    /// A gamepad event.
    Pad(JsEvent),
    /// The gamepad is gone (unplugged, or its device failed).
    PadLost,
}

/// Reads `from` (stdin: the terminal or a pipe) until it ends, sending each key.
pub fn read_keys(mut from: impl Read, to: &Sender<(Input, u64)>) {
    let mut decoder = KeyDecoder::default();
    let mut buf = [0u8; 64];
    while let Ok(n) = from.read(&mut buf) {
        if n == 0 {
            break; // the keys ended; the dead-man rule stops the drone
        }
        let now = runtime::monotonic_ns();
        decoder.feed(&buf[..n], |k| {
            let _ = to.send((Input::Key(k), now));
        });
    }
}

/// Reads the gamepad's events for as long as the channel is open; a device that fails is
/// reported lost and opened again a second later.
pub fn read_pad(cfg: &GamepadConfig, to: &Sender<(Input, u64)>) {
    let mut warned = false;
    loop {
        match std::fs::File::open(&cfg.device) {
            Ok(mut dev) => {
                tracing::info!(device = %cfg.device.display(), "gamepad: hold button {} to fly", cfg.enable_button);
                warned = false;
                let mut e = [0u8; JsEvent::SIZE];
                while dev.read_exact(&mut e).is_ok() {
                    if to
                        .send((Input::Pad(JsEvent::parse(e)), runtime::monotonic_ns()))
                        .is_err()
                    {
                        return;
                    }
                }
                if to.send((Input::PadLost, runtime::monotonic_ns())).is_err() {
                    return;
                }
            }
            Err(e) if !warned => {
                tracing::warn!(device = %cfg.device.display(), "gamepad: {e}; keys only until it is there");
                warned = true;
            }
            Err(_) => {}
        }
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}
