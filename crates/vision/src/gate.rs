//! [`TrackGate`]: the real rig's track states over frames. A blob becomes stable after a
//! number of consistent frames (each within a jump limit of the last), is held at its last
//! stable position through short dropouts, then lost. A jump beyond the limit is rejected
//! (a reflection, another orange thing) and starts acquisition again from the new place.

use serde::Deserialize;

/// Gating thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GateConfig {
    /// Consistent frames before the track is stable.
    pub stable_frames: u32,
    /// Largest frame-to-frame centroid jump that counts as consistent.
    pub max_jump_px: f64,
    /// Frames without a blob during which the last stable blob is held.
    pub hold_frames: u32,
}

impl Default for GateConfig {
    fn default() -> Self {
        Self {
            stable_frames: 6,
            max_jump_px: 50.0,
            hold_frames: 3,
        }
    }
}

/// The gate's verdict on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tracked {
    /// No blob (or lost after the hold).
    None,
    /// A blob, not yet consistent long enough.
    Acquiring {
        /// Centroid.
        u_px: f64,
        /// Centroid.
        v_px: f64,
        /// Area.
        area_px: f64,
    },
    /// A stable blob.
    Stable {
        /// Centroid.
        u_px: f64,
        /// Centroid.
        v_px: f64,
        /// Area.
        area_px: f64,
    },
    /// The last stable blob, held through a dropout.
    Held {
        /// Centroid.
        u_px: f64,
        /// Centroid.
        v_px: f64,
        /// Area.
        area_px: f64,
    },
}

/// The gate's memory.
#[derive(Debug, Clone, Default)]
pub struct TrackGate {
    cfg: GateConfig,
    last: Option<(f64, f64, f64)>,
    stable_last: Option<(f64, f64, f64)>,
    consistent: u32,
    missing: u32,
}

impl TrackGate {
    /// A gate with these thresholds.
    pub fn new(cfg: GateConfig) -> Self {
        Self {
            cfg,
            ..Default::default()
        }
    }

    /// Feeds one frame's detection (`None`: no blob) and returns the track.
    pub fn update(&mut self, blob: Option<(f64, f64, f64)>) -> Tracked {
        let Some((u, v, a)) = blob else {
            self.missing += 1;
            self.last = None;
            self.consistent = 0;
            return match self.stable_last {
                Some((u, v, a)) if self.missing <= self.cfg.hold_frames => Tracked::Held {
                    u_px: u,
                    v_px: v,
                    area_px: a,
                },
                _ => {
                    self.stable_last = None;
                    Tracked::None
                }
            };
        };
        self.missing = 0;
        // Consistency is judged against the last frame's blob, or across a held dropout
        // against the last stable one.
        let reference = self.last.or(self.stable_last);
        let consistent =
            reference.is_some_and(|(lu, lv, _)| (u - lu).hypot(v - lv) <= self.cfg.max_jump_px);
        self.consistent = if consistent { self.consistent + 1 } else { 1 };
        if !consistent {
            self.stable_last = None;
        }
        self.last = Some((u, v, a));
        if self.consistent >= self.cfg.stable_frames || (consistent && self.stable_last.is_some()) {
            self.stable_last = Some((u, v, a));
            Tracked::Stable {
                u_px: u,
                v_px: v,
                area_px: a,
            }
        } else {
            Tracked::Acquiring {
                u_px: u,
                v_px: v,
                area_px: a,
            }
        }
    }
}
