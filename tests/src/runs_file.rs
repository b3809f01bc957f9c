//! A runs file: one JSON object per line, a line appended as each flight lands, so an
//! experiment interrupted anywhere resumes from what it holds.

use std::io::Write as _;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::HarnessError;

/// Every record of `path` (none if it does not exist); a bad line is an error naming it.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, HarnessError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(HarnessError(format!("{}: {e}", path.display()))),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| HarnessError(format!("{} line {}: {e}", path.display(), i + 1)))
        })
        .collect()
}

/// Appends `record` to `path` as one line (the file and its directory made if missing).
pub fn append<T: Serialize>(path: &Path, record: &T) -> Result<(), HarnessError> {
    let name = path.display().to_string();
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| HarnessError(format!("{name}: {e}")))?;
    }
    let line = serde_json::to_string(record).map_err(|e| HarnessError(format!("{name}: {e}")))?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| HarnessError(format!("{name}: {e}")))?;
    writeln!(f, "{line}").map_err(|e| HarnessError(format!("{name}: {e}")))
}
