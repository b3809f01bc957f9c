//! The launcher's terminal handed to one process (`[launch] terminal`): that process's group
//! becomes the terminal's foreground, so it can read keys (a background group that reads is
//! stopped by SIGTTIN) and gets the terminal's Ctrl-C; the launcher takes it back at the end.

/// Whether stdin is a terminal.
fn is_terminal() -> bool {
    // SAFETY: isatty reads the descriptor's type only.
    unsafe { libc::isatty(libc::STDIN_FILENO) == 1 }
}

/// Makes the process group `pgid` the terminal's foreground (nothing without a terminal).
pub fn give_to(pgid: i32) -> std::io::Result<()> {
    set_foreground(pgid)
}

/// Makes the launcher's own group the foreground again.
pub fn take_back() -> std::io::Result<()> {
    // SAFETY: getpgrp has no preconditions.
    set_foreground(unsafe { libc::getpgrp() })
}

fn set_foreground(pgid: i32) -> std::io::Result<()> {
    if !is_terminal() {
        return Ok(());
    }
    // A background group that changes the foreground is sent SIGTTOU, which stops it:
    // ignore it for the call.
    // SAFETY: the old handler is restored before returning; tcsetpgrp only reads its args.
    unsafe {
        let old = libc::signal(libc::SIGTTOU, libc::SIG_IGN);
        let r = libc::tcsetpgrp(libc::STDIN_FILENO, pgid);
        libc::signal(libc::SIGTTOU, old);
        if r != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}
