//! Missions derived from a checked-in one: its relative paths made absolute (the copy lives
//! elsewhere), TOML merged over it, and the process list read back.

use std::path::Path;

use crate::HarnessError;

pub use runtime::config::merge_toml as merge;

/// Writes `base` with `patch` merged over it to `out`; returns the `[launch] processes`.
/// A PID flight without the estimator loses the base's `[model]` ([`drop_unused_model`]).
/// The paths a mission gives relative to itself (iceoryx2 config, models) are made
/// absolute first.
pub fn write_patched(base: &Path, patch: &str, out: &Path) -> Result<Vec<String>, HarnessError> {
    let name = base.display().to_string();
    // Through the loader: a base that `extends` another is read merged.
    let loaded =
        runtime::config::MissionFile::load(base).map_err(|e| HarnessError(e.to_string()))?;
    let text = loaded.text();
    let mut m: toml::Table = text
        .parse()
        .map_err(|e| HarnessError(format!("{name}: {e}")))?;
    let base_dir = base.parent().unwrap_or(Path::new("."));
    for (section, key) in [("bus", "iceoryx2_config"), ("model", "path")] {
        if let Some(v) = m
            .get_mut(section)
            .and_then(|s| s.as_table_mut())
            .and_then(|s| s.get_mut(key))
        {
            if let Some(s) = v.as_str() {
                *v = toml::Value::String(base_dir.join(s).display().to_string());
            }
        }
    }
    let patch: toml::Table = patch
        .parse()
        .map_err(|e| HarnessError(format!("patch of {name}: {e}\n{patch}")))?;
    merge(&mut m, patch);
    drop_unused_model(&mut m);
    let processes = m
        .get("launch")
        .and_then(|l| l.get("processes"))
        .and_then(|p| p.as_array())
        .map(|a| {
            a.iter()
                .filter_map(|p| p.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    let text = toml::to_string(&m).map_err(|e| HarnessError(format!("{name}: {e}")))?;
    std::fs::write(out, text).map_err(|e| HarnessError(format!("{}: {e}", out.display())))?;
    Ok(processes)
}

/// A mission patched to fly the PID controller without the estimator uses no model: its
/// `[model]` goes, or the launcher would train one for it (a merge cannot remove a section).
fn drop_unused_model(m: &mut toml::Table) {
    let pid = m
        .get("mpc_planner")
        .and_then(|p| p.get("controller"))
        .and_then(toml::Value::as_str)
        == Some("pid");
    let estimates = m
        .get("launch")
        .and_then(|l| l.get("processes"))
        .and_then(toml::Value::as_array)
        .is_some_and(|a| a.iter().any(|p| p.as_str() == Some("latent_estimator")));
    if pid && !estimates {
        m.remove("model");
    }
}

/// A path as a TOML string (for patches).
pub fn toml_path(p: &Path) -> String {
    toml::Value::String(p.display().to_string()).to_string()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_pid_flight_without_the_estimator_loses_the_model_and_a_model_flight_keeps_it() {
        let dir = std::env::temp_dir().join(crate::unique_prefix("mission_patch"));
        std::fs::create_dir_all(&dir).unwrap();
        let base = dir.join("base.toml");
        std::fs::write(
            &base,
            "[launch]\nprocesses = [\"logger\", \"latent_estimator\", \"mpc_planner\"]\n\n\
             [model]\npath = \"m.safetensors\"\n\n[mpc_planner]\ncontroller = \"latent\"\n",
        )
        .unwrap();
        let out = dir.join("out.toml");
        let read =
            |p: &Path| -> toml::Table { std::fs::read_to_string(p).unwrap().parse().unwrap() };
        write_patched(&base, "", &out).unwrap();
        let kept = read(&out);
        assert_eq!(
            kept["model"]["path"].as_str(),
            Some(dir.join("m.safetensors").to_str().unwrap())
        );
        let pid = "[launch]\nprocesses = [\"logger\", \"mpc_planner\"]\n\n[mpc_planner]\ncontroller = \"pid\"\n";
        write_patched(&base, pid, &out).unwrap();
        assert!(read(&out).get("model").is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
