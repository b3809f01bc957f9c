//! A gamepad through the Linux joystick interface (`/dev/input/js0`): 8-byte events (time,
//! value, type, number) read from the device. Commands come only while the enable button is
//! held (the dead-man rule of a pad, as in ROS's `teleop_twist_joy`): released, or the pad
//! unplugged, the command is zero. Read directly: the gilrs crate needs libudev's headers,
//! which neither this machine nor CI has.

use std::path::PathBuf;

use serde::Deserialize;
use serde_inline_default::serde_inline_default;

/// `[teleop.gamepad]`: the device and its mapping.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GamepadConfig {
    /// The joystick device.
    #[serde_inline_default(PathBuf::from("/dev/input/js0"))]
    pub device: PathBuf,
    /// The axis numbers that move right, forward and up (an Xbox-style pad: left stick x,
    /// left stick y, right stick y).
    #[serde_inline_default([0, 1, 4])]
    pub axes: [u8; 3],
    /// Whether each axis is reversed (a stick pushed up reads negative).
    #[serde_inline_default([false, true, true])]
    pub invert: [bool; 3],
    /// The button that must be held for the pad to command (4: the left shoulder).
    #[serde_inline_default(4)]
    pub enable_button: u8,
    /// Deflections below this share of full travel read as centred.
    #[serde_inline_default(0.15)]
    pub deadzone: f32,
}

/// One joystick event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JsEvent {
    /// -32767..=32767 for an axis, 0 or 1 for a button.
    pub value: i16,
    /// 1 button, 2 axis (0x80 set: the device's initial state).
    pub kind: u8,
    /// The axis or button.
    pub number: u8,
}

impl JsEvent {
    /// Bytes of one event.
    pub const SIZE: usize = 8;

    /// The event in `bytes` (the kernel's `struct js_event`, native endian).
    pub fn parse(bytes: [u8; Self::SIZE]) -> Self {
        Self {
            value: i16::from_ne_bytes([bytes[4], bytes[5]]),
            kind: bytes[6],
            number: bytes[7],
        }
    }

    /// The bytes of the event (stamped `time_ms`), as the kernel sends it.
    pub fn to_bytes(self, time_ms: u32) -> [u8; Self::SIZE] {
        let t = time_ms.to_ne_bytes();
        let v = self.value.to_ne_bytes();
        [t[0], t[1], t[2], t[3], v[0], v[1], self.kind, self.number]
    }
}

const BUTTON: u8 = 0x01;
const AXIS: u8 = 0x02;
const INIT: u8 = 0x80;

/// The pad's state, from its events.
#[derive(Debug, Clone, Default)]
pub struct Pad {
    axes: [i16; 16],
    buttons: u32,
    /// Unplugged (a read failed): nothing commands.
    lost: bool,
}

impl Pad {
    /// Takes one event.
    pub fn apply(&mut self, e: JsEvent) {
        let n = usize::from(e.number);
        match e.kind & !INIT {
            AXIS if n < self.axes.len() => self.axes[n] = e.value,
            BUTTON if n < 32 => {
                if e.value != 0 {
                    self.buttons |= 1 << n;
                } else {
                    self.buttons &= !(1 << n);
                }
            }
            _ => {}
        }
    }

    /// The pad is gone: it commands nothing until it is back (the reader restarts).
    pub fn lost(&mut self) {
        *self = Self {
            lost: true,
            ..Self::default()
        };
    }

    /// The command (`None`: the enable button is not held, or the pad is gone), each axis at
    /// most `speed`.
    pub fn command(&self, cfg: &GamepadConfig, speed: f32) -> Option<[f32; 3]> {
        let enabled =
            u32::from(cfg.enable_button) < 32 && self.buttons & (1 << cfg.enable_button) != 0;
        if self.lost || !enabled {
            return None;
        }
        let mut c = [0.0f32; 3];
        for (i, out) in c.iter_mut().enumerate() {
            let raw = self
                .axes
                .get(usize::from(cfg.axes[i]))
                .copied()
                .unwrap_or(0);
            let mut x = f32::from(raw) / 32767.0;
            if cfg.invert[i] {
                x = -x;
            }
            *out = if x.abs() < cfg.deadzone {
                0.0
            } else {
                x.clamp(-1.0, 1.0) * speed
            };
        }
        Some(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> GamepadConfig {
        toml::from_str("").unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_pad_commands_only_while_its_enable_button_is_held() {
        let cfg = cfg();
        let mut pad = Pad::default();
        let ev = |kind, number, value| {
            JsEvent::parse(
                JsEvent {
                    value,
                    kind,
                    number,
                }
                .to_bytes(7),
            )
        };
        pad.apply(ev(AXIS | INIT, 0, 0));
        pad.apply(ev(AXIS, 0, 32767)); // right, full
        pad.apply(ev(AXIS, 1, -16384)); // left stick half up: forward
        pad.apply(ev(AXIS, 4, 1000)); // right stick within the deadzone
        assert_eq!(pad.command(&cfg, 0.4), None, "not enabled");
        pad.apply(ev(BUTTON, 4, 1));
        let c = pad.command(&cfg, 0.4).unwrap_or_default();
        assert!(
            (c[0] - 0.4).abs() < 1e-6 && (c[1] - 0.2).abs() < 1e-3 && c[2] == 0.0,
            "{c:?}"
        );
        pad.apply(ev(BUTTON, 4, 0));
        assert_eq!(pad.command(&cfg, 0.4), None, "released");
        pad.apply(ev(BUTTON, 4, 1));
        pad.lost();
        assert_eq!(pad.command(&cfg, 0.4), None, "unplugged");
    }
}
