//! Reading datasets (logs of `sim_world collect`, or of real flights with the latent label in
//! their `dataset` metadata) into episodes of ticks for [`mbrl::model::history`].

use std::path::{Path, PathBuf};

use std::collections::BTreeMap;

use flight_log::LogError;
use mbrl::model::history::Tick;
use shared_types::topics::SIM_GROUND_TRUTH;

use crate::episodes::EpisodeReader;
pub use crate::episodes::PairingCounts;

use flight_log::dataset_record::{LATENT_KEY, NAME_KEY, SOURCE_KEY, SOURCE_REAL, SOURCE_SIMULATOR};
pub use flight_log::DATASET_METADATA;

/// Why a dataset could not be read; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a readable log.
    #[error("reading {path}: {source}")]
    Log {
        /// The file.
        path: PathBuf,
        /// What the log reader said.
        source: LogError,
    },
    /// A message did not decode.
    #[error("{path}: message on {topic} (log time {log_time_ns} ns): {reason}")]
    Message {
        /// The file.
        path: PathBuf,
        /// Its topic.
        topic: String,
        /// Its log time.
        log_time_ns: u64,
        /// What was wrong with it.
        reason: String,
    },
    /// No `dataset` metadata record and no label given: a log, but not a dataset.
    #[error(
        "{path}: no `dataset` metadata record, so no latent label: give one after the file \
         (`--data {path} --label 1.0`) or write it into the log (`train dataset label {path} \
         --latent 1.0`)"
    )]
    NotADataset {
        /// The file.
        path: PathBuf,
    },
    /// The label given differs from the one the log's `dataset` record holds.
    #[error(
        "{path}: its `dataset` record labels it {own:?}, but {given:?} was given: drop the \
         label, or relabel the log (`train dataset label {path} --latent ... --force`)"
    )]
    LabelConflict {
        /// The file.
        path: PathBuf,
        /// The log's label.
        own: Vec<f32>,
        /// The label given.
        given: Vec<f32>,
    },
    /// The `dataset` record has no `latent` label.
    #[error("{path}: `dataset` metadata has no `latent` label")]
    NoLabel {
        /// The file.
        path: PathBuf,
    },
    /// The `latent` label is not a comma-separated list of numbers.
    #[error("{path}: latent label {label:?} is not a list of numbers")]
    BadLabel {
        /// The file.
        path: PathBuf,
        /// The label as written.
        label: String,
    },
    /// No episode has two ticks, so there is no transition to learn from.
    #[error("{path}: no episode with two or more ticks")]
    NoEpisodes {
        /// The file.
        path: PathBuf,
    },
}

/// Where a dataset's transitions were flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Source {
    /// In the simulator (the log has the simulator's ground truth).
    Simulator,
    /// On the rig.
    Real,
}

impl Source {
    /// The name in a `dataset` record's `source` key.
    pub fn name(self) -> &'static str {
        match self {
            Source::Simulator => SOURCE_SIMULATOR,
            Source::Real => SOURCE_REAL,
        }
    }

    /// The source a `dataset` record names, or else what the log shows: a simulated flight
    /// logs the simulator's ground truth, a real one cannot.
    fn of(meta: Option<&BTreeMap<String, String>>, has_truth: bool) -> Self {
        match meta.and_then(|m| m.get(SOURCE_KEY)).map(String::as_str) {
            Some(SOURCE_REAL) => Source::Real,
            Some(SOURCE_SIMULATOR) => Source::Simulator,
            _ if has_truth => Source::Simulator,
            _ => Source::Real,
        }
    }
}

/// One dataset file.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Episodes of ticks.
    pub episodes: Vec<Vec<Tick>>,
    /// The latent label (the `dataset` metadata's, or the one given).
    pub label: Vec<f32>,
    /// A human name of the task (string length or mass).
    pub name: String,
    /// Simulated or real.
    pub source: Source,
    /// What the pairing of commands and observations found.
    pub counts: PairingCounts,
    /// FNV-1a hash of the file's bytes.
    pub hash: u64,
}

impl Dataset {
    /// Ticks in all episodes.
    pub fn ticks(&self) -> usize {
        self.episodes.iter().map(Vec::len).sum()
    }
}

/// Reads one dataset; every malformed message is an error naming the file, topic and step.
/// `label`, if given, labels a log that has none (a flight recorded by the logger); a log
/// whose own label differs is an error, not overridden.
pub fn read(path: &Path, label: Option<&[f32]>) -> Result<Dataset, DatasetError> {
    let bytes = std::fs::read(path).map_err(|source| DatasetError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse(path, &bytes, label)
}

/// [`read`] on a file's bytes; `path` names it in errors.
pub fn parse(path: &Path, bytes: &[u8], label: Option<&[f32]>) -> Result<Dataset, DatasetError> {
    let mut reader = EpisodeReader::default();
    let mut error: Option<DatasetError> = None;
    let mut has_truth = false;
    let summary = flight_log::read_log_bytes(path, bytes, |m| {
        if error.is_some() {
            return;
        }
        has_truth |= m.topic == SIM_GROUND_TRUTH.info.name;
        if let Err(reason) = reader.take(m.topic, m.data) {
            error = Some(DatasetError::Message {
                path: path.to_owned(),
                topic: m.topic.to_owned(),
                log_time_ns: m.log_time_ns,
                reason,
            });
        }
    })
    .map_err(|source| DatasetError::Log {
        path: path.to_owned(),
        source,
    })?;
    if let Some(e) = error {
        return Err(e);
    }
    if let Some(damage) = &summary.damage {
        tracing::warn!(path = %path.display(), "dataset truncated ({damage}); using what was read");
    }
    let meta = summary.metadata.get(DATASET_METADATA);
    let (label, name) = match (meta, label) {
        (Some(meta), given) => {
            let (own, name) = label_and_name(meta, path)?;
            if let Some(given) = given.filter(|g| *g != own.as_slice()) {
                return Err(DatasetError::LabelConflict {
                    path: path.to_owned(),
                    own,
                    given: given.to_vec(),
                });
            }
            (own, name)
        }
        (None, Some(given)) => {
            let stem = path.file_stem().unwrap_or(path.as_os_str());
            (given.to_vec(), stem.to_string_lossy().into_owned())
        }
        (None, None) => {
            return Err(DatasetError::NotADataset {
                path: path.to_owned(),
            })
        }
    };
    let (mut episodes, counts) = reader.finish();
    episodes.retain(|e| e.len() > 1);
    if episodes.is_empty() {
        return Err(DatasetError::NoEpisodes {
            path: path.to_owned(),
        });
    }
    Ok(Dataset {
        episodes,
        label,
        name,
        source: Source::of(meta, has_truth),
        counts,
        hash: mbrl::model::model_file::fnv1a(bytes),
    })
}

/// The dataset's latent label and its task's name, from its `dataset` metadata record.
pub fn label_and_name(
    meta: &BTreeMap<String, String>,
    path: &Path,
) -> Result<(Vec<f32>, String), DatasetError> {
    let label_text = meta.get(LATENT_KEY).ok_or_else(|| DatasetError::NoLabel {
        path: path.to_owned(),
    })?;
    let label = flight_log::dataset_record::parse_latent(label_text).map_err(|_| {
        DatasetError::BadLabel {
            path: path.to_owned(),
            label: label_text.clone(),
        }
    })?;
    if let Some(name) = meta.get(NAME_KEY) {
        return Ok((label, name.clone()));
    }
    let number = |key: &str| meta.get(key).and_then(|v| v.parse::<f64>().ok());
    let name = match (
        label.len(),
        number("string_length_m"),
        number("payload_mass_kg"),
    ) {
        // A task of the family: both of its labels' quantities, rounded.
        (2.., Some(l), Some(m)) => format!("string {:.0} cm, payload {:.0} g", l * 100.0, m * 1e3),
        _ => meta
            .get("string_length_m")
            .map(|l| format!("string {l} m"))
            .or_else(|| {
                meta.get("payload_mass_kg")
                    .map(|m| format!("payload {m} kg"))
            })
            .unwrap_or_else(|| path.display().to_string()),
    };
    Ok((label, name))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use flight_log::{LogWriter, RunMetadata};
    use shared_types::topics::{PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
    use shared_types::{Header, PayloadObservation, VelocityCommand};

    /// A log of one episode of `ticks` ticks, with `dataset` metadata `meta` (none if `None`).
    fn log(dir: &Path, name: &str, meta: Option<&[(&str, &str)]>, ticks: u64) -> PathBuf {
        let path = dir.join(name);
        let mut w = LogWriter::create(&path, 1).unwrap();
        let obs = w
            .add_topic::<PayloadObservation>(&PAYLOAD_OBSERVATION.info)
            .unwrap();
        let cmd = w
            .add_topic::<VelocityCommand>(&VELOCITY_COMMAND.info)
            .unwrap();
        if let Some(meta) = meta {
            let m: RunMetadata = meta
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect();
            w.write_metadata("dataset", &m).unwrap();
        }
        for k in 0..ticks {
            let header = Header {
                step: k,
                stamp_ns: k * 250_000_000,
                seq: k,
            };
            let o = PayloadObservation {
                header,
                u_px: 320.0,
                v_px: 240.0,
                area_px: 400.0,
                track_state: shared_types::TrackState::Stable.to_wire(),
                ..Default::default()
            };
            w.write(obs, &o, header.stamp_ns).unwrap();
            let c = VelocityCommand {
                header,
                vx: 0.1,
                obs_step: k,
                ..Default::default()
            };
            w.write(cmd, &c, header.stamp_ns + 1).unwrap();
        }
        w.finish().unwrap();
        path
    }

    #[test]
    fn a_dataset_reads_and_each_defect_is_its_own_error_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("lft_dataset_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = log(
            &dir,
            "good.mcap",
            Some(&[("latent", "1.0"), ("string_length_m", "0.3")]),
            5,
        );
        let d = read(&good, None).unwrap();
        assert_eq!((d.episodes.len(), d.episodes[0].len()), (1, 5));
        assert_eq!(
            (d.label.as_slice(), d.name.as_str()),
            (&[1.0][..], "string 0.3 m")
        );
        // A task of the family names both quantities.
        let family = log(
            &dir,
            "family.mcap",
            Some(&[
                ("latent", "-0.4,0.6"),
                ("string_length_m", "0.2197357"),
                ("payload_mass_kg", "0.0123"),
            ]),
            5,
        );
        assert_eq!(
            read(&family, None).unwrap().name,
            "string 22 cm, payload 12 g"
        );

        let cases = [
            (log(&dir, "plain.mcap", None, 5), "no `dataset` metadata"),
            (
                log(&dir, "nolabel.mcap", Some(&[("string_length_m", "0.3")]), 5),
                "no `latent` label",
            ),
            (
                log(&dir, "badlabel.mcap", Some(&[("latent", "1.0,x")]), 5),
                "not a list of numbers",
            ),
            (
                log(&dir, "short.mcap", Some(&[("latent", "1.0")]), 1),
                "no episode with two",
            ),
        ];
        for (path, what) in &cases {
            let e = read(path, None).unwrap_err();
            let text = e.to_string();
            assert!(
                text.contains(&path.display().to_string()) && text.contains(what),
                "{text}"
            );
        }
        assert!(matches!(
            read(&cases[0].0, None),
            Err(DatasetError::NotADataset { .. })
        ));
        assert!(matches!(
            read(&cases[2].0, None),
            Err(DatasetError::BadLabel { .. })
        ));
        assert!(matches!(
            read(&dir.join("missing.mcap"), None),
            Err(DatasetError::Io { .. })
        ));
        std::fs::write(dir.join("text.mcap"), "not a log").unwrap();
        assert!(matches!(
            read(&dir.join("text.mcap"), None),
            Err(DatasetError::Log { .. })
        ));

        // A flight without a record is a dataset once labelled; a record's own label is
        // not overridden. Neither log has the simulator's ground truth: real flights.
        let plain = read(&cases[0].0, Some(&[0.5])).unwrap();
        assert_eq!(
            (plain.label.as_slice(), plain.name.as_str()),
            (&[0.5][..], "plain")
        );
        assert_eq!((plain.source, d.source), (Source::Real, Source::Real));
        assert!(read(&good, Some(&[1.0])).is_ok());
        let e = read(&good, Some(&[-1.0])).unwrap_err();
        assert!(matches!(e, DatasetError::LabelConflict { .. }), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
