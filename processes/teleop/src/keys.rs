//! [`KeyDecoder`]: the bytes a terminal sends for keys, decoded (letters, space, the arrows'
//! escape sequences, Ctrl-C), a sequence split across reads included.

/// A key the teleop knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// A printable character (lower-cased).
    Char(char),
    /// ↑.
    Up,
    /// ↓.
    Down,
    /// ←.
    Left,
    /// →.
    Right,
    /// Ctrl-C (in raw mode the terminal sends it as a byte, not as SIGINT).
    Interrupt,
}

/// Bytes in, keys out; remembers an escape sequence cut by the end of a read.
#[derive(Debug, Default, Clone)]
pub struct KeyDecoder {
    /// The start of an escape sequence (`ESC`, `ESC [`) seen so far.
    pending: Vec<u8>,
}

impl KeyDecoder {
    /// Decodes `bytes`, calling `key` for each key in order.
    pub fn feed(&mut self, bytes: &[u8], mut key: impl FnMut(Key)) {
        for &b in bytes {
            if !self.pending.is_empty() {
                self.pending.push(b);
                match self.pending.as_slice() {
                    [0x1b] | [0x1b, b'['] => {}
                    [0x1b, b'[', c] => {
                        let arrow = match c {
                            b'A' => Some(Key::Up),
                            b'B' => Some(Key::Down),
                            b'C' => Some(Key::Right),
                            b'D' => Some(Key::Left),
                            _ => None,
                        };
                        arrow.into_iter().for_each(&mut key);
                        self.pending.clear();
                    }
                    // ESC then something else: not a sequence we know; drop the ESC.
                    _ => self.pending.clear(),
                }
                continue;
            }
            match b {
                0x1b => self.pending.push(b),
                0x03 => key(Key::Interrupt),
                b' '..=b'~' => key(Key::Char(char::from(b).to_ascii_lowercase())),
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(chunks: &[&[u8]]) -> Vec<Key> {
        let mut d = KeyDecoder::default();
        let mut out = Vec::new();
        for c in chunks {
            d.feed(c, |k| out.push(k));
        }
        out
    }

    #[test]
    fn letters_arrows_and_ctrl_c_decode_also_when_a_sequence_is_split() {
        assert_eq!(
            decode(&[b"wD \x1b[A\x03"]),
            [
                Key::Char('w'),
                Key::Char('d'),
                Key::Char(' '),
                Key::Up,
                Key::Interrupt
            ]
        );
        assert_eq!(
            decode(&[b"\x1b", b"[", b"C", b"a"]),
            [Key::Right, Key::Char('a')]
        );
        assert_eq!(
            decode(&[b"\x1bxq\n"]),
            [Key::Char('q')],
            "an unknown sequence is dropped"
        );
    }
}
