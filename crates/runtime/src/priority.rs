//! [`lower_priority`]: a process whose work can wait (the latent estimator's anytime
//! inference) gives way to the ones that must keep the 0.25 s period (planner, link, camera)
//! when they compete for the two cores. Linux nice values are per thread and inherited by the
//! threads created later, so a process calls this first.

/// Sets the calling thread's nice value (0 normal … 19 lowest; raising it needs no privilege).
pub fn lower_priority(nice: i32) -> std::io::Result<()> {
    // SAFETY: setpriority(2) on the calling thread (who = 0) touches no memory of ours.
    let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_lowers_its_own_priority_and_its_new_threads_inherit_it() {
        std::thread::spawn(|| {
            lower_priority(7).unwrap();
            // SAFETY: getpriority(2) of the calling thread.
            let own = unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) };
            let child = std::thread::spawn(|| unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) })
                .join()
                .unwrap();
            assert_eq!((own, child), (7, 7));
        })
        .join()
        .unwrap();
    }
}
