//! [`RandomExplorer`]: the smoothed random velocity commands of data collection, steering
//! back when the payload nears the edge of the image (or of the usable depth range). Two
//! styles: `random` (a new random target every tick) and `pilot` (each stick held for about
//! a second before it moves, around the paths' working area: what a person flying the
//! drone by hand gives, as the paper's data were piloted [P]).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use shared_types::{PayloadObservation, TrackState};

use crate::noise::{NoiseStreams, Stream};

/// How the explorer moves.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorerParams {
    /// Largest command magnitude per axis (normalised).
    pub max_command: f64,
    /// Smoothing of successive random targets (0: white noise, towards 1: slow drift).
    pub smoothing: f64,
    /// Distance from the image edge at which steering back starts.
    pub margin_px: f64,
    /// Blob areas outside this range steer the drone back in depth.
    pub area_range_px: (f64, f64),
    /// Image size.
    pub image_px: (f64, f64),
    /// Probability per tick and axis that the random target is held (0: a new one every
    /// tick; 0.75: held for 4 ticks, 1 s, on average).
    pub hold_prob: f64,
}

impl Default for ExplorerParams {
    fn default() -> Self {
        Self {
            max_command: 0.8,
            smoothing: 0.6,
            margin_px: 90.0,
            area_range_px: (90.0, 600.0),
            image_px: (
                shared_types::IMAGE_WIDTH_PX as f64,
                shared_types::IMAGE_HEIGHT_PX as f64,
            ),
            hold_prob: 0.0,
        }
    }
}

impl ExplorerParams {
    /// A pilot's style: sticks held about a second, the payload kept around the paths'
    /// working area (u and v within the square's and circle's span plus a margin, the
    /// figure-8's range of depth). Hold time and margins chosen.
    pub fn pilot() -> Self {
        Self {
            margin_px: 120.0,
            area_range_px: (80.0, 420.0),
            hold_prob: 0.75,
            ..Self::default()
        }
    }
}

/// The exploration styles of `sim_world collect` (`[sim_world] explorer`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExplorerStyle {
    /// A new random target every tick ([`ExplorerParams::default`]).
    #[default]
    Random,
    /// Sticks held about a second, around the working area ([`ExplorerParams::pilot`]).
    Pilot,
}

impl ExplorerStyle {
    /// The parameters of the style.
    pub fn params(self) -> ExplorerParams {
        match self {
            ExplorerStyle::Random => ExplorerParams::default(),
            ExplorerStyle::Pilot => ExplorerParams::pilot(),
        }
    }
}

/// Generates one command per tick from the latest observation.
#[derive(Debug, Clone)]
pub struct RandomExplorer {
    params: ExplorerParams,
    rng: ChaCha8Rng,
    command: [f64; 3],
    /// The random target before steering (held by a pilot).
    target: [f64; 3],
    last_seen: Option<(f64, f64, f64)>,
}

impl RandomExplorer {
    /// An explorer drawing from the commands stream of `noise`.
    pub fn new(params: ExplorerParams, noise: &NoiseStreams) -> Self {
        Self {
            params,
            rng: noise.rng(Stream::Commands),
            command: [0.0; 3],
            target: [0.0; 3],
            last_seen: None,
        }
    }

    /// The command (vx, vy, vz) for the tick of `obs`.
    pub fn next(&mut self, obs: &PayloadObservation) -> [f64; 3] {
        let p = &self.params;
        let m = p.max_command;
        let mut target = [0.0; 3];
        for t in &mut target {
            *t = self.rng.random_range(-m..=m);
        }
        if p.hold_prob > 0.0 {
            for (t, held) in target.iter_mut().zip(self.target) {
                if self.rng.random::<f64>() < p.hold_prob {
                    *t = held;
                }
            }
            self.target = target;
        }
        if matches!(obs.track(), Some(TrackState::Stable | TrackState::Held)) {
            self.last_seen = Some((
                f64::from(obs.u_px),
                f64::from(obs.v_px),
                f64::from(obs.area_px),
            ));
        }
        if let Some((u, v, area)) = self.last_seen {
            let (w, h) = p.image_px;
            // Steering overrides the random target on an axis when the payload is near an
            // edge: vx moves u, vz moves v (up is towards v = 0), vy moves away (area falls).
            if u < p.margin_px {
                target[0] = m;
            } else if u > w - p.margin_px {
                target[0] = -m;
            }
            if v < p.margin_px {
                target[2] = -m;
            } else if v > h - p.margin_px {
                target[2] = m;
            }
            if area > p.area_range_px.1 {
                target[1] = m;
            } else if area < p.area_range_px.0 {
                target[1] = -m;
            }
        }
        let a = p.smoothing;
        for (c, t) in self.command.iter_mut().zip(target) {
            *c = (a * *c + (1.0 - a) * t).clamp(-m, m);
        }
        self.command
    }
}
