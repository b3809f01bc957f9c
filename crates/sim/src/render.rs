//! [`FrameRenderer`]: synthetic 640×480 RGB frames of the coloured payload on a textured
//! background, with lighting changes and sensor noise, from the same pinhole camera as the
//! tracker model, so a pixel-level camera tracker can be tested against known ground truth.

use nalgebra::Vector3;
use rand::RngCore;
use rand_chacha::ChaCha8Rng;

use crate::camera::{Blob, Camera};
use crate::noise::{NoiseStreams, Stream};

/// How frames look.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderParams {
    /// Payload colour (RGB) under full light; the default is a saturated orange.
    pub payload_rgb: [u8; 3],
    /// Brightness of the scene, 1 = nominal.
    pub light_gain: f32,
    /// Left-to-right brightness change across the image (a window on one side).
    pub light_gradient: f32,
    /// Standard deviation of the per-pixel sensor noise, in 8-bit levels.
    pub noise_sigma: f32,
}

impl Default for RenderParams {
    fn default() -> Self {
        Self {
            payload_rgb: [235, 110, 30],
            light_gain: 1.0,
            light_gradient: 0.15,
            noise_sigma: 3.0,
        }
    }
}

/// One rendered frame: tightly packed RGB8 rows, top row first. Pixel (x, y) covers
/// [x, x+1) × [y, y+1) of the camera's image plane, so a blob's centroid is the mean of
/// (x + 0.5, y + 0.5) over its pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Width.
    pub width_px: u32,
    /// Height.
    pub height_px: u32,
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
}

/// Renders frames into one reused buffer.
#[derive(Debug, Clone)]
pub struct FrameRenderer {
    params: RenderParams,
    camera: Camera,
    background: Vec<u8>,
    noise: ChaCha8Rng,
    noise_bytes: Vec<u8>,
    frame: Frame,
}

/// Edge supersampling per axis: the disc's edge pixels are covered in 8×8 sub-samples, so the
/// rendered area matches π r² to a fraction of a pixel.
const SUPERSAMPLE: u32 = 8;

impl FrameRenderer {
    /// A renderer for `camera`, drawing noise from the pixel stream of `noise`.
    pub fn new(params: RenderParams, camera: Camera, noise: &NoiseStreams) -> Self {
        let (w, h) = (camera.params().width_px, camera.params().height_px);
        let n = (w * h * 3) as usize;
        let mut r = Self {
            params,
            background: vec![0; n],
            noise: noise.rng(Stream::Pixels),
            noise_bytes: vec![0; 2 * (w * h) as usize],
            frame: Frame {
                width_px: w,
                height_px: h,
                rgb: vec![0; n],
            },
            camera,
        };
        r.paint_background();
        r
    }

    /// A wall of pale tiles with darker grout and a soft stain pattern: texture for a
    /// tracker to ignore, in low-saturation colours unlike the payload's.
    fn paint_background(&mut self) {
        let (w, h) = (self.frame.width_px, self.frame.height_px);
        for y in 0..h {
            for x in 0..w {
                let grout = x % 48 < 2 || y % 48 < 2;
                let stain = ((x as f32 * 0.031).sin() * (y as f32 * 0.047).cos() * 12.0) as i32;
                let base: [i32; 3] = if grout {
                    [120, 118, 112]
                } else {
                    [190, 192, 186]
                };
                let i = ((y * w + x) * 3) as usize;
                for (c, (out, b)) in self.background[i..i + 3].iter_mut().zip(base).enumerate() {
                    *out = (b + stain - 4 * c as i32).clamp(0, 255) as u8;
                }
            }
        }
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Renders the payload (a sphere of the camera's payload radius) at `payload_m`; returns
    /// the frame and the exact blob drawn (`None` if it is not in view).
    pub fn render(&mut self, payload_m: &Vector3<f64>) -> (&Frame, Option<Blob>) {
        let (w, h) = (self.frame.width_px as usize, self.frame.height_px as usize);
        let p = &self.params;
        // Lighting: a gain and a horizontal gradient over the whole scene.
        let gain_at =
            |x: usize| p.light_gain * (1.0 + p.light_gradient * (x as f32 / w as f32 - 0.5));
        self.noise.fill_bytes(&mut self.noise_bytes);
        let sigma = p.noise_sigma;
        let blob = self.camera.project(payload_m);
        let (cu, cv, r) = match blob {
            Some(b) => (b.u_px, b.v_px, (b.area_px / std::f64::consts::PI).sqrt()),
            None => (-1e9, -1e9, 0.0),
        };
        let (x0, x1) = (
            ((cu - r - 1.0).floor().max(0.0)) as usize,
            ((cu + r + 1.0).ceil().max(0.0) as usize).min(w),
        );
        let (y0, y1) = (
            ((cv - r - 1.0).floor().max(0.0)) as usize,
            ((cv + r + 1.0).ceil().max(0.0) as usize).min(h),
        );
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 3;
                let mut rgb = [
                    f32::from(self.background[i]),
                    f32::from(self.background[i + 1]),
                    f32::from(self.background[i + 2]),
                ];
                if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                    let cover = coverage(x as f64, y as f64, cu, cv, r);
                    if cover > 0.0 {
                        // Lambert-ish shading: the sphere is lit from the upper left.
                        let (dx, dy) = ((x as f64 + 0.5 - cu) / r, (y as f64 + 0.5 - cv) / r);
                        let shade = (0.85 - 0.15 * (dx + dy)).clamp(0.6, 1.0) as f32;
                        for (v, col) in rgb.iter_mut().zip(p.payload_rgb) {
                            let col = f32::from(col) * shade;
                            *v = *v * (1.0 - cover as f32) + col * cover as f32;
                        }
                    }
                }
                let g = gain_at(x);
                // Sensor noise: two uniform bytes summed, a triangular law with σ ≈ 104 levels
                // scaled to `sigma`; the same for the three channels (luminance noise).
                let k = 2 * (y * w + x);
                let n = (f32::from(self.noise_bytes[k]) + f32::from(self.noise_bytes[k + 1])
                    - 255.0)
                    * (sigma / 104.2);
                for (out, v) in self.frame.rgb[i..i + 3].iter_mut().zip(rgb) {
                    *out = (v * g + n).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        (&self.frame, blob)
    }
}

/// Fraction of pixel (x, y) inside the disc of radius r centred at (cu, cv).
fn coverage(x: f64, y: f64, cu: f64, cv: f64, r: f64) -> f64 {
    // Fully in or out when the pixel's corners all agree.
    let d = |px: f64, py: f64| (px - cu).powi(2) + (py - cv).powi(2) <= r * r;
    let corners = [d(x, y), d(x + 1.0, y), d(x, y + 1.0), d(x + 1.0, y + 1.0)];
    let near = ((x + 0.5 - cu).powi(2) + (y + 0.5 - cv).powi(2)).sqrt();
    if corners.iter().all(|&c| c) && near < r {
        return 1.0;
    }
    if !corners.iter().any(|&c| c) && near > r + 1.0 {
        return 0.0;
    }
    let s = SUPERSAMPLE;
    let mut inside = 0;
    for j in 0..s {
        for i in 0..s {
            let px = x + (f64::from(i) + 0.5) / f64::from(s);
            let py = y + (f64::from(j) + 0.5) / f64::from(s);
            inside += u32::from(d(px, py));
        }
    }
    f64::from(inside) / f64::from(s * s)
}
