//! What the simulated camera sends: the tracker model's observations ("model"), or rendered
//! frames over shared memory for a real camera_tracker ("pixels").

use nalgebra::Vector3;
use runtime::{Bus, FramePublisher, Publisher};
use serde::Deserialize;
use shared_types::{FrameHeader, PayloadObservation, PixelFormat};
use sim::{Camera, FrameRenderer, NoiseStreams, RenderParams, SimWorldParams};

/// `[sim_world] camera`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraMode {
    /// `PayloadObservation`s from the tracker model (noise, dropouts, latency).
    #[default]
    Model,
    /// 640×480 frames rendered at the camera rate, for camera_tracker (`source = shm`).
    Pixels,
}

/// Where camera frames go.
pub struct CameraOut {
    pixels: Option<(FrameRenderer, FramePublisher)>,
    /// While the camera is stuck: the image it keeps sending.
    frozen: Option<Vec<u8>>,
    freeze: bool,
}

impl CameraOut {
    /// The output for `mode`; the renderer draws its sensor noise from `seed`'s pixel stream.
    pub fn new(
        mode: CameraMode,
        world: &SimWorldParams,
        seed: u64,
        bus: &Bus,
    ) -> anyhow::Result<Self> {
        let pixels = match mode {
            CameraMode::Model => None,
            CameraMode::Pixels => Some((
                FrameRenderer::new(
                    RenderParams::default(),
                    Camera::new(world.camera.clone()),
                    &NoiseStreams::new(seed),
                ),
                FramePublisher::create(bus)?,
            )),
        };
        Ok(Self {
            pixels,
            frozen: None,
            freeze: false,
        })
    }

    /// Sticks the camera (it repeats its next image until unstuck) or unsticks it.
    pub fn set_frozen(&mut self, frozen: bool) {
        self.freeze = frozen;
        if !frozen {
            self.frozen = None;
        }
    }

    /// Sends one camera frame: `obs` (already stamped) as it is, or the rendered image of
    /// the payload at `payload_m` (`None`: hidden) with `obs`'s sequence and stamp.
    pub fn frame(
        &mut self,
        observations: &mut Publisher<PayloadObservation>,
        obs: &PayloadObservation,
        payload_m: Option<&Vector3<f64>>,
    ) -> anyhow::Result<()> {
        let Some((renderer, frames)) = &mut self.pixels else {
            observations.send(*obs)?;
            return Ok(());
        };
        // Out of every view: a hidden payload is simply not drawn.
        let away = Vector3::new(1e6, 0.0, 0.0);
        let (image, _) = renderer.render(payload_m.unwrap_or(&away));
        // Rendered either way, so the noise stream stays where it would be.
        let rgb: &[u8] = match (&mut self.frozen, self.freeze) {
            (Some(stuck), true) => stuck,
            (None, true) => self.frozen.insert(image.rgb.clone()),
            (_, false) => &image.rgb,
        };
        let mut h = FrameHeader {
            frame_seq: obs.frame_seq,
            width_px: image.width_px,
            height_px: image.height_px,
            format: PixelFormat::Rgb8.to_wire(),
            ..Default::default()
        };
        h.header.step = obs.header.step;
        h.header.stamp_ns = obs.header.stamp_ns;
        frames.send(h, rgb)?;
        Ok(())
    }
}

/// Whether world time `t_ns` is in one of the `frozen_frames` intervals.
pub fn frozen_at(intervals: &[[f64; 2]], t_ns: u64) -> bool {
    let t_s = t_ns as f64 * 1e-9;
    intervals.iter().any(|w| (w[0]..w[1]).contains(&t_s))
}
