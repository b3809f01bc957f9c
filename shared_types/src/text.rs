//! [`Text32`], [`Text64`], [`Text256`]: short, fixed-size UTF-8 strings (process names,
//! labels, source files, log lines), one definition for every capacity.

use crate::field::{write_json_string, FieldType, WireField};
use iceoryx2::prelude::ZeroCopySend;

macro_rules! text_type {
    ($(#[doc = $doc:literal])* $name:ident, $capacity:literal, $type_name:literal) => {
        $(#[doc = $doc])*
        #[repr(C)]
        #[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend)]
        #[type_name($type_name)]
        pub struct $name {
            bytes: [u8; $capacity],
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    bytes: [0; $capacity],
                }
            }
        }

        impl $name {
            /// Capacity in bytes.
            pub const CAPACITY: usize = $capacity;

            /// Stores `s`, cut at the last character boundary that fits.
            pub fn new(s: &str) -> Self {
                let mut end = s.len().min(Self::CAPACITY);
                while !s.is_char_boundary(end) {
                    end -= 1;
                }
                let mut bytes = [0u8; $capacity];
                bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
                Self { bytes }
            }

            /// The stored text; bytes that are not UTF-8 (written by a foreign or faulty
            /// process) end the string there.
            pub fn as_str(&self) -> &str {
                let len = self
                    .bytes
                    .iter()
                    .position(|&b| b == 0)
                    .unwrap_or(Self::CAPACITY);
                match core::str::from_utf8(&self.bytes[..len]) {
                    Ok(s) => s,
                    Err(e) => {
                        core::str::from_utf8(&self.bytes[..e.valid_up_to()]).unwrap_or_default()
                    }
                }
            }
        }

        impl core::fmt::Debug for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                core::fmt::Debug::fmt(self.as_str(), f)
            }
        }

        impl WireField for $name {
            const TYPE: FieldType = FieldType::Text($capacity);
            fn write_json(&self, out: &mut String) {
                write_json_string(self.as_str(), out);
            }

            fn read_json(&mut self, v: &serde_json::Value) -> Result<(), String> {
                let s = v
                    .as_str()
                    .ok_or_else(|| format!("expected a string, got {v}"))?;
                if s.len() > Self::CAPACITY {
                    return Err(format!("{} bytes, at most {}", s.len(), Self::CAPACITY));
                }
                *self = Self::new(s);
                Ok(())
            }
        }
    };
}

text_type!(
    /// A NUL-padded UTF-8 string of at most 32 bytes.
    Text32,
    32,
    "latent_flight::Text32::v1"
);
text_type!(
    /// A NUL-padded UTF-8 string of at most 64 bytes.
    Text64,
    64,
    "latent_flight::Text64::v1"
);
text_type!(
    /// A NUL-padded UTF-8 string of at most 256 bytes.
    Text256,
    256,
    "latent_flight::Text256::v1"
);
