//! [`Text32`]: a short, fixed-size UTF-8 string (process names, labels).

use crate::field::{write_json_string, FieldType, WireField};
use iceoryx2::prelude::ZeroCopySend;

/// A NUL-padded UTF-8 string of at most 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("latent_flight::Text32::v1")]
pub struct Text32 {
    bytes: [u8; 32],
}

impl Text32 {
    /// Capacity in bytes.
    pub const CAPACITY: usize = 32;

    /// Stores `s`, cut at the last character boundary that fits.
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(Self::CAPACITY);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0u8; 32];
        bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        Self { bytes }
    }

    /// The stored text; bytes that are not UTF-8 (written by a foreign or faulty process)
    /// end the string there.
    pub fn as_str(&self) -> &str {
        let len = self.bytes.iter().position(|&b| b == 0).unwrap_or(32);
        match core::str::from_utf8(&self.bytes[..len]) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&self.bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

impl core::fmt::Debug for Text32 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl WireField for Text32 {
    const TYPE: FieldType = FieldType::Text(32);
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
