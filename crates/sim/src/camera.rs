//! The external camera: a pinhole model looking horizontally at the flight plane
//! ([`Camera`]) and what a colour-blob tracker makes of the image ([`TrackerModel`]):
//! centroid and area noise, integer quantisation, random and burst dropouts, latency.

use std::collections::VecDeque;

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;

use crate::noise::{NoiseStreams, Stream};

/// Pinhole camera parameters. The camera looks along world +y (away from it), image u to
/// world +x, image v to world −z: vx moves u, vz moves v, vy changes the blob area.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Image width.
    pub width_px: u32,
    /// Image height.
    pub height_px: u32,
    /// Focal length.
    pub focal_px: f64,
    /// Camera centre in the world frame.
    pub position_m: [f64; 3],
    /// Radius of the (spherical) payload.
    pub payload_radius_m: f64,
    /// Frame rate.
    pub fps: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            width_px: 640,
            height_px: 480,
            focal_px: 600.0,
            position_m: [0.0, -2.5, 1.0],
            payload_radius_m: 0.03,
            fps: 30.0,
        }
    }
}

/// A payload blob in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Centroid u (0 = left edge).
    pub u_px: f64,
    /// Centroid v (0 = top edge).
    pub v_px: f64,
    /// Area.
    pub area_px: f64,
}

/// The pinhole camera.
#[derive(Debug, Clone)]
pub struct Camera {
    params: CameraParams,
}

impl Camera {
    /// A camera with these parameters.
    pub fn new(params: CameraParams) -> Self {
        Self { params }
    }

    /// The parameters.
    pub fn params(&self) -> &CameraParams {
        &self.params
    }

    /// Noise-free blob of a payload at `p_m`; `None` when it is behind the camera or its
    /// centre is outside the image.
    pub fn project(&self, p_m: &Vector3<f64>) -> Option<Blob> {
        let c = &self.params;
        let depth = p_m.y - c.position_m[1];
        if depth <= 0.05 {
            return None;
        }
        let u = c.width_px as f64 / 2.0 + c.focal_px * (p_m.x - c.position_m[0]) / depth;
        let v = c.height_px as f64 / 2.0 - c.focal_px * (p_m.z - c.position_m[2]) / depth;
        if !self.in_image(u, v) {
            return None;
        }
        let r_px = c.focal_px * c.payload_radius_m / depth;
        Some(Blob {
            u_px: u,
            v_px: v,
            area_px: std::f64::consts::PI * r_px * r_px,
        })
    }

    fn in_image(&self, u: f64, v: f64) -> bool {
        (0.0..self.params.width_px as f64).contains(&u)
            && (0.0..self.params.height_px as f64).contains(&v)
    }
}

/// How the tracker degrades the true blob.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerNoiseParams {
    /// Standard deviation of the centroid noise, per axis.
    pub centroid_sigma_px: f64,
    /// Relative standard deviation of the area noise.
    pub area_rel_sigma: f64,
    /// Probability that a single frame is lost.
    pub dropout_prob: f64,
    /// Probability per frame that a burst of lost frames starts.
    pub burst_start_prob: f64,
    /// Probability per frame that a burst goes on.
    pub burst_continue_prob: f64,
    /// Frames between exposure and the tracker's output.
    pub latency_frames: usize,
    /// Round centroid and area to whole pixels, as a pixel-counting tracker does.
    pub quantize: bool,
}

impl Default for TrackerNoiseParams {
    fn default() -> Self {
        Self {
            centroid_sigma_px: 1.0,
            area_rel_sigma: 0.10,
            dropout_prob: 0.01,
            burst_start_prob: 0.002,
            burst_continue_prob: 0.85,
            latency_frames: 2,
            quantize: true,
        }
    }
}

impl TrackerNoiseParams {
    /// No noise, no dropouts, no latency: the camera's truth.
    pub fn noiseless() -> Self {
        Self {
            centroid_sigma_px: 0.0,
            area_rel_sigma: 0.0,
            dropout_prob: 0.0,
            burst_start_prob: 0.0,
            burst_continue_prob: 0.0,
            latency_frames: 0,
            quantize: false,
        }
    }
}

/// The tracker's view of successive frames.
#[derive(Debug, Clone)]
pub struct TrackerModel {
    params: TrackerNoiseParams,
    centroid: ChaCha8Rng,
    area: ChaCha8Rng,
    dropout: ChaCha8Rng,
    in_burst: bool,
    delayed: VecDeque<Option<Blob>>,
}

impl TrackerModel {
    /// A tracker drawing from the streams of `noise`.
    pub fn new(params: TrackerNoiseParams, noise: &NoiseStreams) -> Self {
        Self {
            delayed: VecDeque::with_capacity(params.latency_frames + 1),
            params,
            centroid: noise.rng(Stream::Centroid),
            area: noise.rng(Stream::Area),
            dropout: noise.rng(Stream::Dropout),
            in_burst: false,
        }
    }

    /// The tracker's output for the frame whose true blob is `truth` (`None` while the
    /// latency pipeline fills, on a dropout, or when the blob is out of frame).
    pub fn frame(&mut self, truth: Option<Blob>, camera: &Camera) -> Option<Blob> {
        // Every frame draws the same numbers whatever happens, so the streams stay aligned
        // across runs that differ only in what the payload did.
        let n_u: f64 = StandardNormal.sample(&mut self.centroid);
        let n_v: f64 = StandardNormal.sample(&mut self.centroid);
        let n_a: f64 = StandardNormal.sample(&mut self.area);
        let single: f64 = self.dropout.random();
        let burst: f64 = self.dropout.random();

        self.delayed.push_back(truth);
        if self.delayed.len() <= self.params.latency_frames {
            return None;
        }
        let seen = self.delayed.pop_front().flatten();

        let p = &self.params;
        self.in_burst = if self.in_burst {
            burst < p.burst_continue_prob
        } else {
            burst < p.burst_start_prob
        };
        if self.in_burst || single < p.dropout_prob {
            return None;
        }
        let blob = seen?;
        let mut u = blob.u_px + p.centroid_sigma_px * n_u;
        let mut v = blob.v_px + p.centroid_sigma_px * n_v;
        let mut area = (blob.area_px * (1.0 + p.area_rel_sigma * n_a)).max(1.0);
        if p.quantize {
            u = u.round();
            v = v.round();
            area = area.round();
        }
        camera.in_image(u, v).then_some(Blob {
            u_px: u,
            v_px: v,
            area_px: area,
        })
    }
}
