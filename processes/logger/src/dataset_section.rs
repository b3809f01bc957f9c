//! The mission's `[dataset]` section: the task label of a flight flown to collect data (an
//! explorer's, or one flown by hand). The logger writes it as the log's `dataset` record, so
//! the log trains as it is (`train --data LOG`).

use anyhow::bail;
use flight_log::dataset_record::{
    format_latent, LATENT_KEY, NAME_KEY, SOURCE_KEY, SOURCE_REAL, SOURCE_SIMULATOR,
};
use flight_log::RunMetadata;
use runtime::config::MissionFile;
use serde::Deserialize;

/// The `[dataset]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSection {
    /// The task's latent label (`[1.0]`; `[length, mass]` on the family's scale).
    #[serde(default)]
    pub latent: Option<Vec<f32>>,
    /// The task's name (`30cm`).
    #[serde(default)]
    pub name: Option<String>,
    /// `real` or `simulator` (default: `train` tells them apart by the simulator's ground
    /// truth in the log).
    #[serde(default)]
    pub source: Option<String>,
}

/// The `dataset` record of the mission's `[dataset]` section, its label replaced by `label`
/// (`logger --label`, from `launch --label`) if given; `None` without a label.
pub fn dataset_record(
    mission: &MissionFile,
    label: Option<&[f32]>,
) -> anyhow::Result<Option<RunMetadata>> {
    let section: DatasetSection = mission.section_or_empty("dataset")?;
    if let Some(source) = section.source.as_deref() {
        if source != SOURCE_REAL && source != SOURCE_SIMULATOR {
            bail!(mission.invalid(
                "dataset.source",
                format!("{source:?}: must be \"{SOURCE_REAL}\" or \"{SOURCE_SIMULATOR}\"")
            ));
        }
    }
    let latent = match (label, section.latent.as_deref()) {
        (Some(l), _) | (None, Some(l)) => l,
        (None, None) => return Ok(None),
    };
    if latent.is_empty() || !latent.iter().all(|x| x.is_finite()) {
        bail!(mission.invalid("dataset.latent", "must be one or more finite numbers"));
    }
    let mut record = RunMetadata::new();
    record.insert(LATENT_KEY.into(), format_latent(latent));
    if let Some(name) = section.name {
        record.insert(NAME_KEY.into(), name);
    }
    if let Some(source) = section.source {
        record.insert(SOURCE_KEY.into(), source);
    }
    Ok(Some(record))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn mission(text: &str) -> MissionFile {
        MissionFile::parse("m.toml".into(), text.into()).unwrap()
    }

    #[test]
    fn the_section_or_the_command_line_labels_the_log() {
        assert_eq!(dataset_record(&mission(""), None).unwrap(), None);
        let m = mission("[dataset]\nlatent = [1.0]\nname = \"30cm\"\nsource = \"real\"\n");
        let r = dataset_record(&m, None).unwrap().unwrap();
        assert_eq!(
            (
                r["latent"].as_str(),
                r["name"].as_str(),
                r["source"].as_str()
            ),
            ("1", "30cm", "real")
        );
        let r = dataset_record(&m, Some(&[-1.0, 0.5])).unwrap().unwrap();
        assert_eq!(r["latent"], "-1,0.5", "the command line wins");
        let r = dataset_record(&mission(""), Some(&[0.5])).unwrap().unwrap();
        assert_eq!(r.len(), 1);
        for bad in ["source = \"lab\"", "latent = []", "lable = [1.0]"] {
            let e = dataset_record(&mission(&format!("[dataset]\n{bad}\n")), None).unwrap_err();
            assert!(format!("{e:#}").contains("dataset"), "{e:#}");
        }
    }
}
