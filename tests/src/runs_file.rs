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

/// The records of `path` flown by build `build` (`build_of` names each record's): a file
/// that holds another build's records is moved aside to `runs-<its build>.jsonl` first,
/// so flights of two builds never mix in one table; `who` names the driver in the notice.
pub fn read_of_build<T: DeserializeOwned>(
    path: &Path,
    build: &str,
    build_of: impl Fn(&T) -> &str,
    who: &str,
) -> Result<Vec<T>, HarnessError> {
    let records: Vec<T> = read(path)?;
    let Some(old) = records.iter().map(&build_of).find(|b| *b != build) else {
        return Ok(records);
    };
    let aside = path.with_file_name(format!("runs-{old}.jsonl"));
    std::fs::rename(path, &aside).map_err(|e| HarnessError(format!("{}: {e}", aside.display())))?;
    eprintln!(
        "{who}: {} holds another build's flights: moved to {}",
        path.display(),
        aside.display()
    );
    Ok(Vec::new())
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct R {
        build: String,
        n: u64,
    }

    #[test]
    fn another_builds_records_are_moved_aside_never_mixed_in() {
        let dir = crate::TempDir::new("runs_file").unwrap();
        let path = dir.path().join("x/runs.jsonl");
        for n in 0..2 {
            append(
                &path,
                &R {
                    build: "a".into(),
                    n,
                },
            )
            .unwrap();
        }
        let of_a = read_of_build(&path, "a", |r: &R| &r.build, "test").unwrap();
        assert_eq!(of_a.len(), 2);
        assert!(read_of_build(&path, "b", |r: &R| &r.build, "test")
            .unwrap()
            .is_empty());
        assert!(!path.exists());
        let aside: Vec<R> = read(&path.with_file_name("runs-a.jsonl")).unwrap();
        assert_eq!(aside, of_a);
        std::fs::write(&path, "{not json\n").unwrap();
        assert!(read::<R>(&path).unwrap_err().0.contains("line 1"));
    }
}
