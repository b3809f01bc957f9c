//! [`BlobTracker`]: one frame in, the payload's blob and track state out.

use serde::Deserialize;

use crate::components::{largest_component, Components};
use crate::gate::{GateConfig, TrackGate, Tracked};
use crate::hsv::{hsv_mask, HsvRange};
use crate::morphology::erode_3x3;

/// The tracker's settings (the `[camera_tracker.tracker]` section).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Colour of the payload.
    pub hsv: HsvRange,
    /// Track gating.
    pub gate: GateConfig,
    /// Smallest blob taken for the payload (smaller ones are noise).
    pub min_area_px: u64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            hsv: HsvRange::default(),
            gate: GateConfig::default(),
            min_area_px: 12,
        }
    }
}

/// The raw detection of one frame, before gating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Centroid.
    pub u_px: f64,
    /// Centroid.
    pub v_px: f64,
    /// Area.
    pub area_px: f64,
}

/// HSV mask → 3×3 open (by reconstruction) → largest component → gate, with buffers reused across frames.
#[derive(Debug, Clone)]
pub struct BlobTracker {
    cfg: TrackerConfig,
    gate: TrackGate,
    mask: Vec<u8>,
    eroded: Vec<u8>,
    scratch: Vec<u8>,
    components: Components,
}

impl BlobTracker {
    /// A tracker with these settings.
    pub fn new(cfg: TrackerConfig) -> Self {
        Self {
            gate: TrackGate::new(cfg.gate),
            cfg,
            mask: Vec::new(),
            eroded: Vec::new(),
            scratch: Vec::new(),
            components: Components::default(),
        }
    }

    /// The payload in one RGB8 frame, without gating (`None`: no blob big enough).
    pub fn detect(&mut self, rgb: &[u8], width: usize, height: usize) -> Option<Detection> {
        if width == 0 || rgb.len() != width * height * 3 {
            return None;
        }
        hsv_mask(rgb, &self.cfg.hsv, &mut self.mask);
        // Open by reconstruction: components whose 3×3 erosion is empty (specks, lines)
        // are dropped; the others keep every pixel.
        erode_3x3(
            &self.mask,
            width,
            height,
            &mut self.eroded,
            &mut self.scratch,
        );
        largest_component(&self.mask, width, Some(&self.eroded), &mut self.components)
            .filter(|c| c.area_px >= self.cfg.min_area_px.max(1))
            .map(|c| Detection {
                u_px: c.u_px(),
                v_px: c.v_px(),
                area_px: c.area_px as f64,
            })
    }

    /// A frame with no new picture (a repeat of the last one): gated as a frame without a
    /// blob, so the track is held briefly, then lost.
    pub fn no_new_picture(&mut self) -> Tracked {
        self.gate.update(None)
    }

    /// Detects and gates one frame. A frame of the wrong size counts as no blob.
    pub fn track(&mut self, rgb: &[u8], width: usize, height: usize) -> Tracked {
        let d = self.detect(rgb, width, height);
        self.gate.update(d.map(|d| (d.u_px, d.v_px, d.area_px)))
    }
}
