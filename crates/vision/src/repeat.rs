//! [`RepeatedFrames`]: tells a stuck camera from a live one. A live sensor's noise (a few
//! levels per pixel) makes two real frames differ somewhere, so a frame identical, byte for
//! byte, to the one before it is an old picture under a new stamp: a frozen driver or pipe.
//! Tracking it would report a payload that stands still while the real one moves.

/// Compares each frame with the one before it, by a 64-bit digest (no copy of the frame).
#[derive(Debug, Clone, Default)]
pub struct RepeatedFrames {
    last: Option<(usize, u64)>,
    repeats: u64,
}

impl RepeatedFrames {
    /// A check that has seen no frame yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether `frame` is the same bytes as the frame before it (then counted).
    pub fn is_repeat(&mut self, frame: &[u8]) -> bool {
        let this = (frame.len(), digest(frame));
        let repeat = self.last == Some(this);
        self.last = Some(this);
        self.repeats += u64::from(repeat);
        repeat
    }

    /// Frames that repeated the one before them, so far.
    pub fn repeats(&self) -> u64 {
        self.repeats
    }
}

/// A multiply-xor digest over 8-byte words. Each step is a bijection of the state (the
/// multiplier is odd), so frames that differ in a single word always digest differently;
/// more differences collide with probability about 2⁻⁶⁴. About 0.1 ms for 640×480 RGB8.
fn digest(bytes: &[u8]) -> u64 {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut h = 0xCBF2_9CE4_8422_2325u64;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        let mut b = [0u8; 8];
        b.copy_from_slice(w);
        h = (h ^ u64::from_le_bytes(b)).wrapping_mul(K).rotate_left(23);
    }
    for &b in words.remainder() {
        h = (h ^ u64::from(b)).wrapping_mul(K).rotate_left(23);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_frame_is_caught_and_any_changed_byte_is_not_a_repeat() {
        let mut check = RepeatedFrames::new();
        let mut frame: Vec<u8> = (0..640 * 480 * 3).map(|i| (i * 7 % 251) as u8).collect();
        assert!(!check.is_repeat(&frame), "the first frame repeats nothing");
        assert!(check.is_repeat(&frame));
        assert!(check.is_repeat(&frame));
        // One level of one pixel anywhere, also in the tail past the last whole word.
        for at in [0, 1, 4097, frame.len() / 2, frame.len() - 1] {
            frame[at] ^= 1;
            assert!(!check.is_repeat(&frame), "byte {at} changed");
        }
        assert_eq!(check.repeats(), 2);
        // Same bytes, different size: not the same frame.
        assert!(!check.is_repeat(&frame[..frame.len() - 3]));
    }
}
