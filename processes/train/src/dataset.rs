//! Reading datasets (logs of `sim_world collect`, or of real flights with the latent label in
//! their `dataset` metadata) into episodes of ticks for [`mbrl::model::history`].

use std::path::Path;

use anyhow::{bail, Context};
use mbrl::model::history::{normalise_obs, Tick};
use shared_types::topics::{PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{
    PayloadObservation, TaskEvent, TaskEventKind, TrackState, VelocityCommand, WireMessage,
};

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

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Reads one dataset; every malformed message is an error naming the file, topic and step.
pub fn read(path: &Path) -> anyhow::Result<Dataset> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    parse(path, &bytes)
}

/// [`read`] on a file's bytes; `path` names it in errors.
pub fn parse(path: &Path, bytes: &[u8]) -> anyhow::Result<Dataset> {
    let mut episodes: Vec<Vec<Tick>> = Vec::new();
    let mut pending: Option<(u64, Option<[f32; 3]>)> = None;
    let mut error: Option<anyhow::Error> = None;
    let summary = flight_log::read_log_bytes(path, bytes, |m| {
        if error.is_some() {
            return;
        }
        let result = (|| -> anyhow::Result<()> {
            if m.topic == TASK_EVENT.info.name {
                let e = TaskEvent::from_json(m.data).map_err(anyhow::Error::msg)?;
                if e.kind()
                    .is_some_and(|k| k == TaskEventKind::PathStart || k.flushes_adaptation())
                {
                    episodes.push(Vec::new());
                    pending = None;
                }
            } else if m.topic == PAYLOAD_OBSERVATION.info.name {
                let o = PayloadObservation::from_json(m.data).map_err(anyhow::Error::msg)?;
                let tracked = matches!(o.track(), Some(TrackState::Stable | TrackState::Held))
                    && o.u_px.is_finite()
                    && o.v_px.is_finite()
                    && o.area_px.is_finite();
                pending = Some((
                    o.header.step,
                    tracked.then(|| normalise_obs(o.u_px, o.v_px, o.area_px)),
                ));
            } else if m.topic == VELOCITY_COMMAND.info.name {
                let c = VelocityCommand::from_json(m.data).map_err(anyhow::Error::msg)?;
                // The command of tick k follows observation k in the file.
                if let Some((step, obs)) = pending.take() {
                    if step == c.header.step {
                        if episodes.is_empty() {
                            episodes.push(Vec::new());
                        }
                        if let Some(ep) = episodes.last_mut() {
                            ep.push(Tick {
                                obs,
                                action: [c.vx, c.vy, c.vz],
                            });
                        }
                    }
                }
            }
            Ok(())
        })();
        if let Err(e) = result {
            error = Some(e.context(format!(
                "{}: message on {} (log time {} ns)",
                path.display(),
                m.topic,
                m.log_time_ns
            )));
        }
    })
    .with_context(|| format!("reading {}", path.display()))?;
    if let Some(e) = error {
        return Err(e);
    }
    if let Some(damage) = &summary.damage {
        tracing::warn!(path = %path.display(), "dataset truncated ({damage}); using what was read");
    }
    let meta = summary.metadata.get("dataset").with_context(|| {
        format!(
            "{}: no `dataset` metadata record (not a dataset?)",
            path.display()
        )
    })?;
    let label_text = meta.get("latent").with_context(|| {
        format!(
            "{}: `dataset` metadata has no `latent` label",
            path.display()
        )
    })?;
    let label = label_text
        .split(',')
        .map(|s| s.trim().parse::<f32>())
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| {
            format!(
                "{}: latent label {label_text:?} is not a list of numbers",
                path.display()
            )
        })?;
    let name = meta
        .get("string_length_m")
        .map(|l| format!("string {l} m"))
        .or_else(|| {
            meta.get("payload_mass_kg")
                .map(|m| format!("payload {m} kg"))
        })
        .unwrap_or_else(|| path.display().to_string());
    episodes.retain(|e| e.len() > 1);
    if episodes.is_empty() {
        bail!("{}: no episode with two or more ticks", path.display());
    }
    Ok(Dataset {
        episodes,
        label,
        name,
        hash: fnv1a(bytes),
    })
}
