//! Camera frames as `foxglove.CompressedImage`: downscaled by a whole factor, JPEG-encoded,
//! base64 in the JSON.

use base64::Engine as _;

use super::time_json;
use crate::LogError;

/// Averages each `factor` × `factor` block of the packed RGB8 image `src` (`width` ×
/// `height`) into one pixel of `dst` (resized to fit); returns the new size. A factor of 1
/// copies. Rows and columns that do not fill a whole block are dropped.
pub fn downscale_rgb(
    src: &[u8],
    (width, height): (usize, usize),
    factor: usize,
    dst: &mut Vec<u8>,
) -> (usize, usize) {
    let f = factor.max(1);
    // Only the rows `src` holds (a short buffer gives a shorter image, never a panic).
    let rows = if width == 0 {
        0
    } else {
        (src.len() / (width * 3)).min(height)
    };
    let (w, h) = (width / f, rows / f);
    dst.clear();
    dst.resize(w * h * 3, 0);
    let area = (f * f) as u32;
    for (y, out_row) in dst.chunks_exact_mut((w * 3).max(1)).enumerate().take(h) {
        for (x, out) in out_row.chunks_exact_mut(3).enumerate() {
            let mut sum = [0u32; 3];
            for dy in 0..f {
                let start = ((y * f + dy) * width + x * f) * 3;
                for px in src[start..start + f * 3].chunks_exact(3) {
                    for (s, &v) in sum.iter_mut().zip(px) {
                        *s += u32::from(v);
                    }
                }
            }
            for (o, s) in out.iter_mut().zip(sum) {
                // The block's rounded mean: at most 255.
                *o = ((s + area / 2) / area) as u8;
            }
        }
    }
    (w, h)
}

/// Encodes frames as `foxglove.CompressedImage` JSON, reusing its buffers.
#[derive(Debug)]
pub struct ImageEncoder {
    quality: u8,
    jpeg: Vec<u8>,
}

impl ImageEncoder {
    /// An encoder at JPEG `quality` (1–100).
    pub fn new(quality: u8) -> Self {
        Self {
            quality: quality.clamp(1, 100),
            jpeg: Vec::new(),
        }
    }

    /// Appends the RGB8 image `rgb` (`width` × `height`, at most 65535 each) captured at
    /// `stamp_ns` (wall clock) by camera `frame_id` as a `foxglove.CompressedImage` message.
    pub fn write_json(
        &mut self,
        rgb: &[u8],
        (width, height): (usize, usize),
        stamp_ns: u64,
        frame_id: &str,
        out: &mut String,
    ) -> Result<(), LogError> {
        let size = |n: usize| u16::try_from(n).map_err(|_| LogError::Image(format!("{n} px")));
        let (w, h) = (size(width)?, size(height)?);
        self.jpeg.clear();
        jpeg_encoder::Encoder::new(&mut self.jpeg, self.quality)
            .encode(rgb, w, h, jpeg_encoder::ColorType::Rgb)
            .map_err(|e| LogError::Image(format!("{width}×{height}: {e}")))?;
        out.push_str("{\"timestamp\":");
        time_json(stamp_ns, out);
        out.push_str(",\"frame_id\":");
        shared_types::write_json_string(frame_id, out);
        out.push_str(",\"format\":\"jpeg\",\"data\":\"");
        base64::engine::general_purpose::STANDARD.encode_string(&self.jpeg, out);
        out.push_str("\"}");
        Ok(())
    }
}
