//! [`Reply`]: what the drone answers to a command.

use std::fmt;

/// A reply datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    /// `ok`.
    Ok,
    /// `error …` (the drone's reason, possibly empty).
    Error(String),
    /// The value of a read command (`87`, `12s`, `10dm`, `100.0`).
    Value(String),
}

impl Reply {
    /// Parses a reply datagram; anything that is neither `ok` nor `error…` is a value.
    pub fn parse(datagram: &[u8]) -> Self {
        let text = String::from_utf8_lossy(datagram);
        let text = text.trim();
        if text == "ok" {
            Reply::Ok
        } else if let Some(rest) = text.strip_prefix("error") {
            Reply::Error(rest.trim().to_owned())
        } else {
            Reply::Value(text.to_owned())
        }
    }

    /// A value reply as a number, ignoring a unit suffix (`12s` → 12, `10dm` → 10).
    pub fn number(&self) -> Option<f64> {
        match self {
            Reply::Value(v) => {
                let end = v
                    .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
                    .unwrap_or(v.len());
                v[..end].parse().ok()
            }
            _ => None,
        }
    }
}

impl fmt::Display for Reply {
    /// The reply's wire text.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reply::Ok => f.write_str("ok"),
            Reply::Error(reason) if reason.is_empty() => f.write_str("error"),
            Reply::Error(reason) => write!(f, "error {reason}"),
            Reply::Value(v) => f.write_str(v),
        }
    }
}
