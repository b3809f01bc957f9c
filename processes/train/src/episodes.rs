//! [`EpisodeReader`]: a log's observations, commands and task events into episodes of ticks.
//!
//! A tick is a command with the observation it answered: `(obs_step, obs_frame_seq)` of the
//! command names the observation's `(header.step, frame_seq)`. That pairing holds in both of
//! the logs there are: a lockstep dataset (`sim_world collect`), where command k answers
//! observation k, and a real-time flight recorded by the logger, where the camera sends
//! about 8 observations per tick and the command answers the newest one. Messages may come
//! in any order (the logger drains topics in turns), so the ticks are built at the end.

use std::collections::HashMap;

use mbrl::model::history::{normalise_obs, Tick};
use shared_types::topics::{PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{
    PayloadObservation, TaskEvent, TaskEventKind, VelocityCommand, WireMessage, NO_FRAME,
};

/// What the pairing found, beside the ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PairingCounts {
    /// Commands read.
    pub commands: u64,
    /// Ticks whose payload was not tracked (or that answered no fresh frame, or the same
    /// frame as the tick before: the camera gave nothing new).
    pub untracked: u64,
    /// Commands whose observation is not in the log (a lost message): the episode is cut
    /// there rather than bridged.
    pub missing_observation: u64,
    /// Places where the command steps jump (a missed tick): the episode is cut there, since
    /// a transition must span one period.
    pub gaps: u64,
}

/// Gathers a log's messages; [`EpisodeReader::finish`] pairs them into episodes.
#[derive(Debug, Default)]
pub struct EpisodeReader {
    /// Observations by `(step, frame_seq)`: normalised, `None` when not tracked.
    observations: HashMap<(u64, u64), Option<[f32; 3]>>,
    /// Commands as (step, obs_step, obs_frame_seq, action).
    commands: Vec<(u64, u64, u64, [f32; 3])>,
    /// Steps at which an episode starts (a path start, or a change of task).
    starts: Vec<u64>,
}

impl EpisodeReader {
    /// Takes one message of the log (other topics are ignored).
    pub fn take(&mut self, topic: &str, data: &[u8]) -> Result<(), String> {
        if topic == TASK_EVENT.info.name {
            let e = TaskEvent::from_json(data)?;
            if e.kind()
                .is_some_and(|k| k == TaskEventKind::PathStart || k.flushes_adaptation())
            {
                self.starts.push(e.header.step);
            }
        } else if topic == PAYLOAD_OBSERVATION.info.name {
            let o = PayloadObservation::from_json(data)?;
            let tracked =
                o.is_tracked() && o.u_px.is_finite() && o.v_px.is_finite() && o.area_px.is_finite();
            self.observations.insert(
                (o.header.step, o.frame_seq),
                tracked.then(|| normalise_obs(o.u_px, o.v_px, o.area_px)),
            );
        } else if topic == VELOCITY_COMMAND.info.name {
            let c = VelocityCommand::from_json(data)?;
            self.commands.push((
                c.header.step,
                c.obs_step,
                c.obs_frame_seq,
                [c.vx, c.vy, c.vz],
            ));
        }
        Ok(())
    }

    /// The episodes (each of consecutive ticks, in step order) and the counts.
    pub fn finish(mut self) -> (Vec<Vec<Tick>>, PairingCounts) {
        self.commands.sort_by_key(|c| c.0);
        self.starts.sort_unstable();
        let mut counts = PairingCounts {
            commands: self.commands.len() as u64,
            ..PairingCounts::default()
        };
        let mut episodes: Vec<Vec<Tick>> = Vec::new();
        let mut starts = self.starts.iter().peekable();
        let mut last: Option<(u64, u64, u64)> = None;
        for &(step, obs_step, frame, action) in &self.commands {
            let mut cut = last.is_none();
            while starts.next_if(|&&s| s <= step).is_some() {
                cut = true;
            }
            if let Some((prev, ..)) = last {
                if step == prev {
                    continue; // a second command for one tick: the first was flown
                }
                if step != prev + 1 && !cut {
                    counts.gaps += 1;
                    cut = true;
                }
            }
            let obs = if frame == NO_FRAME || last.is_some_and(|l| (l.1, l.2) == (obs_step, frame))
            {
                Some(None)
            } else {
                self.observations.get(&(obs_step, frame)).copied()
            };
            last = Some((step, obs_step, frame));
            let Some(obs) = obs else {
                counts.missing_observation += 1;
                // The next tick starts a new episode.
                last = None;
                continue;
            };
            if obs.is_none() {
                counts.untracked += 1;
            }
            if cut || episodes.is_empty() {
                episodes.push(Vec::new());
            }
            if let Some(e) = episodes.last_mut() {
                e.push(Tick { obs, action });
            }
        }
        (episodes, counts)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use shared_types::{Header, TrackState};

    fn observation(step: u64, frame_seq: u64, tracked: bool) -> Vec<u8> {
        let o = PayloadObservation {
            header: Header {
                step,
                ..Header::default()
            },
            frame_seq,
            u_px: 320.0,
            v_px: 240.0,
            area_px: 400.0,
            track_state: if tracked {
                TrackState::Stable
            } else {
                TrackState::None
            }
            .to_wire(),
            ..Default::default()
        };
        o.to_json().into_bytes()
    }

    fn command(step: u64, obs_step: u64, frame: u64) -> Vec<u8> {
        let c = VelocityCommand {
            header: Header {
                step,
                ..Header::default()
            },
            vx: step as f32,
            obs_step,
            obs_frame_seq: frame,
            ..Default::default()
        };
        c.to_json().into_bytes()
    }

    fn start(step: u64) -> Vec<u8> {
        let mut e = TaskEvent {
            kind: TaskEventKind::PathStart.to_wire(),
            ..Default::default()
        };
        e.header.step = step;
        e.to_json().into_bytes()
    }

    #[test]
    fn real_time_ticks_pair_each_command_with_the_frame_it_answered_in_any_order() {
        let (obs, cmd, ev) = (
            PAYLOAD_OBSERVATION.info.name,
            VELOCITY_COMMAND.info.name,
            TASK_EVENT.info.name,
        );
        let mut r = EpisodeReader::default();
        // Eight frames per tick; commands answer frames 7, 15, 23; the command of tick 11
        // arrives before its frame; tick 12 answers frame 15 again (the camera stalled).
        for f in 0..24 {
            r.take(obs, &observation(10 + f / 8, f, f != 23)).unwrap();
        }
        r.take(cmd, &command(11, 10, 7)).unwrap();
        r.take(ev, &start(10)).unwrap();
        r.take(cmd, &command(10, 9, 99)).unwrap(); // frame 99 was never logged
        r.take(cmd, &command(12, 11, 15)).unwrap();
        r.take(cmd, &command(13, 11, 15)).unwrap();
        r.take(cmd, &command(13, 11, 15)).unwrap(); // a duplicate
        r.take(cmd, &command(14, 12, 23)).unwrap();
        r.take(cmd, &command(15, 12, NO_FRAME)).unwrap();
        r.take(cmd, &command(17, 12, 23)).unwrap(); // tick 16 is missing
        let (episodes, counts) = r.finish();
        let shape: Vec<Vec<(bool, f32)>> = episodes
            .iter()
            .map(|e| e.iter().map(|t| (t.obs.is_some(), t.action[0])).collect())
            .collect();
        assert_eq!(
            shape,
            [
                vec![
                    (true, 11.0),
                    (true, 12.0),
                    (false, 13.0),
                    (false, 14.0),
                    (false, 15.0)
                ],
                vec![(false, 17.0)]
            ]
        );
        assert_eq!(
            counts,
            PairingCounts {
                commands: 8,
                untracked: 4,
                missing_observation: 1,
                gaps: 1
            }
        );
    }
}
