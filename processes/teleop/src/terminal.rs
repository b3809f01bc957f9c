//! [`RawMode`]: the terminal in raw mode while teleop runs (each key as it is pressed, not
//! at Enter, and not echoed), restored on drop, also after an error.

/// The terminal's settings before raw mode, restored on drop; `None` when stdin is not a
/// terminal (a pipe: the scripted tests), which needs nothing.
pub struct RawMode {
    saved: Option<libc::termios>,
}

impl RawMode {
    /// Raw mode on stdin if it is a terminal.
    pub fn enter() -> std::io::Result<Self> {
        // SAFETY: isatty reads the descriptor's type only.
        if unsafe { libc::isatty(libc::STDIN_FILENO) } != 1 {
            return Ok(Self { saved: None });
        }
        // SAFETY: `t` is a valid termios for tcgetattr to fill and for tcsetattr to read.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(libc::STDIN_FILENO, &mut t) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            let saved = t;
            libc::cfmakeraw(&mut t);
            // Output keeps its newline translation, so log lines still start at the margin.
            t.c_oflag |= libc::OPOST;
            if libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, &t) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(Self { saved: Some(saved) })
        }
    }

    /// Whether the terminal is in raw mode (stdin is a terminal).
    pub fn active(&self) -> bool {
        self.saved.is_some()
    }
}

impl Drop for RawMode {
    fn drop(&mut self) {
        if let Some(t) = &self.saved {
            // SAFETY: restores settings tcgetattr returned for this descriptor.
            unsafe {
                libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, t);
            }
        }
    }
}
