//! The log directory's item: it exists (or can be made), a file can be written in it, and
//! its file system has room for the flight's log.

use std::path::Path;

use crate::checklist::Check;

const LOGS: &str = "log directory writable, space";

/// The item for the log directory `dir`, which needs `min_free_mb` free.
pub fn check_log_dir(dir: &Path, min_free_mb: f64) -> Check {
    if let Err(e) = std::fs::create_dir_all(dir) {
        return Check::fail(LOGS, format!("cannot create {}: {e}", dir.display()));
    }
    let probe = dir.join(format!(".preflight-{}", std::process::id()));
    let written = std::fs::write(&probe, b"preflight");
    let _ = std::fs::remove_file(&probe);
    if let Err(e) = written {
        return Check::fail(LOGS, format!("cannot write in {}: {e}", dir.display()));
    }
    match free_mb(dir) {
        Ok(free) if free >= min_free_mb => {
            Check::pass(LOGS, format!("{} ({free:.0} MB free)", dir.display()))
        }
        Ok(free) => Check::fail(
            LOGS,
            format!(
                "{} has {free:.0} MB free, below the {min_free_mb:.0} MB needed \
                 ([preflight] min_free_mb): make room, or set [logger] dir elsewhere",
                dir.display()
            ),
        ),
        Err(e) => Check::fail(LOGS, format!("free space of {}: {e}", dir.display())),
    }
}

/// Free space for an unprivileged user on the file system of `dir`, MB.
fn free_mb(dir: &Path) -> std::io::Result<f64> {
    use std::os::unix::ffi::OsStrExt;
    let path = std::ffi::CString::new(dir.as_os_str().as_bytes())
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
    // SAFETY: `path` is a NUL-terminated string and `st` a writable statvfs, both live for
    // the call.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut st) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(st.f_bavail as f64 * st.f_frsize as f64 / 1e6)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checklist::Verdict;

    #[test]
    fn a_writable_directory_passes_and_a_path_under_a_file_fails_naming_it() {
        let dir = std::env::temp_dir().join(format!("lf_preflight_disk_{}", std::process::id()));
        let ok = check_log_dir(&dir.join("logs"), 0.0);
        assert!(matches!(ok.verdict, Verdict::Pass(_)), "{ok:?}");
        let short = check_log_dir(&dir.join("logs"), 1e15);
        assert!(
            matches!(&short.verdict, Verdict::Fail(t) if t.contains("MB free, below")),
            "{short:?}"
        );
        let file = dir.join("file");
        std::fs::write(&file, b"x").unwrap_or_else(|e| panic!("{e}"));
        let bad = check_log_dir(&file.join("logs"), 0.0);
        assert!(
            matches!(&bad.verdict, Verdict::Fail(t) if t.contains("cannot create")),
            "{bad:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
