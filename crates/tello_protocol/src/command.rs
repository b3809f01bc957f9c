//! [`Command`]: what the link sends to the drone.

use std::fmt;

/// A read command (`battery?` …), answered with a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Query {
    /// `battery?`: charge in percent.
    Battery,
    /// `speed?`: the speed setting in cm/s.
    Speed,
    /// `time?`: motor-on time, e.g. `12s`.
    Time,
    /// `height?`: height, e.g. `10dm`.
    Height,
}

impl Query {
    fn word(self) -> &'static str {
        match self {
            Query::Battery => "battery?",
            Query::Speed => "speed?",
            Query::Time => "time?",
            Query::Height => "height?",
        }
    }
}

/// A command of the SDK.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `command`: enter SDK mode (the handshake).
    Sdk,
    /// `takeoff`.
    Takeoff,
    /// `land`.
    Land,
    /// `emergency`: stop the motors at once.
    Emergency,
    /// `streamon`: start the video stream.
    StreamOn,
    /// `streamoff`.
    StreamOff,
    /// `rc a b c d`: right, forward, up, yaw rate, each −100..100; no reply.
    Rc {
        /// Right (+) / left.
        right: i8,
        /// Forward (+) / back.
        forward: i8,
        /// Up (+) / down.
        up: i8,
        /// Clockwise (+) yaw rate.
        yaw: i8,
    },
    /// A read command.
    Read(Query),
}

/// A command text the SDK does not accept.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CommandError {
    /// Not UTF-8 text.
    #[error("not text")]
    NotText,
    /// A word no command starts with.
    #[error("unknown command {0:?}")]
    Unknown(String),
    /// The right command with the wrong arguments.
    #[error("bad arguments for {command}: {reason}")]
    Arguments {
        /// The command word.
        command: &'static str,
        /// What is wrong.
        reason: String,
    },
}

impl Command {
    /// `rc` from normalised −1..1 values (clamped), scaled to −100..100.
    pub fn rc_from_normalised(right: f32, forward: f32, up: f32, yaw: f32) -> Self {
        let s = |v: f32| {
            if v.is_finite() {
                (v.clamp(-1.0, 1.0) * 100.0).round() as i8
            } else {
                0
            }
        };
        Command::Rc {
            right: s(right),
            forward: s(forward),
            up: s(up),
            yaw: s(yaw),
        }
    }

    /// Whether the drone answers this command (every command but `rc`).
    pub fn expects_reply(&self) -> bool {
        !matches!(self, Command::Rc { .. })
    }

    /// Parses one datagram's text (surrounding whitespace ignored).
    pub fn parse(datagram: &[u8]) -> Result<Self, CommandError> {
        let text = std::str::from_utf8(datagram).map_err(|_| CommandError::NotText)?;
        let mut words = text.split_ascii_whitespace();
        let first = words.next().unwrap_or("");
        let args: Vec<&str> = words.collect();
        let no_args = |cmd: Command, name: &'static str| {
            if args.is_empty() {
                Ok(cmd)
            } else {
                Err(CommandError::Arguments {
                    command: name,
                    reason: format!("takes no arguments, got {}", args.len()),
                })
            }
        };
        match first {
            "command" => no_args(Command::Sdk, "command"),
            "takeoff" => no_args(Command::Takeoff, "takeoff"),
            "land" => no_args(Command::Land, "land"),
            "emergency" => no_args(Command::Emergency, "emergency"),
            "streamon" => no_args(Command::StreamOn, "streamon"),
            "streamoff" => no_args(Command::StreamOff, "streamoff"),
            "battery?" => no_args(Command::Read(Query::Battery), "battery?"),
            "speed?" => no_args(Command::Read(Query::Speed), "speed?"),
            "time?" => no_args(Command::Read(Query::Time), "time?"),
            "height?" => no_args(Command::Read(Query::Height), "height?"),
            "rc" => {
                if args.len() != 4 {
                    return Err(CommandError::Arguments {
                        command: "rc",
                        reason: format!("takes 4 values, got {}", args.len()),
                    });
                }
                let mut v = [0i8; 4];
                for (slot, a) in v.iter_mut().zip(&args) {
                    let n: i32 = a.parse().map_err(|_| CommandError::Arguments {
                        command: "rc",
                        reason: format!("{a:?} is not an integer"),
                    })?;
                    if !(-100..=100).contains(&n) {
                        return Err(CommandError::Arguments {
                            command: "rc",
                            reason: format!("{n} is outside -100..100"),
                        });
                    }
                    *slot = n as i8;
                }
                Ok(Command::Rc {
                    right: v[0],
                    forward: v[1],
                    up: v[2],
                    yaw: v[3],
                })
            }
            other => Err(CommandError::Unknown(other.chars().take(32).collect())),
        }
    }
}

impl fmt::Display for Command {
    /// The command's wire text.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Command::Sdk => f.write_str("command"),
            Command::Takeoff => f.write_str("takeoff"),
            Command::Land => f.write_str("land"),
            Command::Emergency => f.write_str("emergency"),
            Command::StreamOn => f.write_str("streamon"),
            Command::StreamOff => f.write_str("streamoff"),
            Command::Rc {
                right,
                forward,
                up,
                yaw,
            } => write!(f, "rc {right} {forward} {up} {yaw}"),
            Command::Read(q) => f.write_str(q.word()),
        }
    }
}
