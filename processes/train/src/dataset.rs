//! Reading datasets (logs of `sim_world collect`, or of real flights with the latent label in
//! their `dataset` metadata) into episodes of ticks for [`mbrl::model::history`].

use std::path::{Path, PathBuf};

use flight_log::LogError;
use mbrl::model::history::{normalise_obs, Tick};
use shared_types::topics::{PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{PayloadObservation, TaskEvent, TaskEventKind, VelocityCommand, WireMessage};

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
    /// No `dataset` metadata record: a log, but not a dataset.
    #[error("{path}: no `dataset` metadata record (not a dataset?)")]
    NotADataset {
        /// The file.
        path: PathBuf,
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

/// One dataset file.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Episodes of ticks.
    pub episodes: Vec<Vec<Tick>>,
    /// The latent label from the `dataset` metadata.
    pub label: Vec<f32>,
    /// A human name of the task (string length or mass).
    pub name: String,
    /// FNV-1a hash of the file's bytes.
    pub hash: u64,
}

/// Reads one dataset; every malformed message is an error naming the file, topic and step.
pub fn read(path: &Path) -> Result<Dataset, DatasetError> {
    let bytes = std::fs::read(path).map_err(|source| DatasetError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse(path, &bytes)
}

/// [`read`] on a file's bytes; `path` names it in errors.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Dataset, DatasetError> {
    let mut reader = EpisodeReader::default();
    let mut error: Option<DatasetError> = None;
    let summary = flight_log::read_log_bytes(path, bytes, |m| {
        if error.is_some() {
            return;
        }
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
    let meta = summary
        .metadata
        .get("dataset")
        .ok_or_else(|| DatasetError::NotADataset {
            path: path.to_owned(),
        })?;
    let (label, name) = label_and_name(meta, path)?;
    let mut episodes = reader.episodes;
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
        hash: mbrl::model::model_file::fnv1a(bytes),
    })
}

/// A dataset's episodes as its messages are read: each observation paired with the
/// command of its tick (which follows it in the file); a path start or a task change
/// starts an episode.
#[derive(Default)]
struct EpisodeReader {
    episodes: Vec<Vec<Tick>>,
    pending: Option<(u64, Option<[f32; 3]>)>,
}

impl EpisodeReader {
    fn take(&mut self, topic: &str, data: &[u8]) -> Result<(), String> {
        if topic == TASK_EVENT.info.name {
            let e = TaskEvent::from_json(data)?;
            if e.kind()
                .is_some_and(|k| k == TaskEventKind::PathStart || k.flushes_adaptation())
            {
                self.episodes.push(Vec::new());
                self.pending = None;
            }
        } else if topic == PAYLOAD_OBSERVATION.info.name {
            let o = PayloadObservation::from_json(data)?;
            let tracked =
                o.is_tracked() && o.u_px.is_finite() && o.v_px.is_finite() && o.area_px.is_finite();
            self.pending = Some((
                o.header.step,
                tracked.then(|| normalise_obs(o.u_px, o.v_px, o.area_px)),
            ));
        } else if topic == VELOCITY_COMMAND.info.name {
            let c = VelocityCommand::from_json(data)?;
            let Some((step, obs)) = self.pending.take() else {
                return Ok(());
            };
            if step == c.header.step {
                if self.episodes.is_empty() {
                    self.episodes.push(Vec::new());
                }
                if let Some(ep) = self.episodes.last_mut() {
                    ep.push(Tick {
                        obs,
                        action: [c.vx, c.vy, c.vz],
                    });
                }
            }
        }
        Ok(())
    }
}

/// The dataset's latent label and its task's name, from its `dataset` metadata record.
fn label_and_name(
    meta: &std::collections::BTreeMap<String, String>,
    path: &Path,
) -> Result<(Vec<f32>, String), DatasetError> {
    let label_text = meta.get("latent").ok_or_else(|| DatasetError::NoLabel {
        path: path.to_owned(),
    })?;
    let label = label_text
        .split(',')
        .map(|s| s.trim().parse::<f32>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|_| DatasetError::BadLabel {
            path: path.to_owned(),
            label: label_text.clone(),
        })?;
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
    use shared_types::Header;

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
        let d = read(&good).unwrap();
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
        assert_eq!(read(&family).unwrap().name, "string 22 cm, payload 12 g");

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
            let e = read(path).unwrap_err();
            let text = e.to_string();
            assert!(
                text.contains(&path.display().to_string()) && text.contains(what),
                "{text}"
            );
        }
        assert!(matches!(
            read(&cases[0].0),
            Err(DatasetError::NotADataset { .. })
        ));
        assert!(matches!(
            read(&cases[2].0),
            Err(DatasetError::BadLabel { .. })
        ));
        assert!(matches!(
            read(&dir.join("missing.mcap")),
            Err(DatasetError::Io { .. })
        ));
        std::fs::write(dir.join("text.mcap"), "not a log").unwrap();
        assert!(matches!(
            read(&dir.join("text.mcap")),
            Err(DatasetError::Log { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
