//! `camera_tracker calibrate`: HSV bounds for the payload from the mission's camera or
//! recording, with a mask preview to check them by eye and the TOML lines to paste.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use vision::{hsv_mask, propose, Proposal, Region, VideoFrame};

use crate::config::TrackerProcessConfig;
use crate::source::{open_source, OpenedSource};

/// What to calibrate on.
#[derive(Debug, Clone)]
pub struct CalibrateRequest {
    /// Frames to read.
    pub frames: usize,
    /// Where the payload is (`None`: around the most saturated compact blob).
    pub region: Option<Region>,
    /// Where to write the mask preview.
    pub preview: PathBuf,
}

/// Parses `x,y,w,h` (px).
pub fn parse_region(text: &str) -> anyhow::Result<Region> {
    let v: Vec<usize> = text
        .split(',')
        .map(|p| p.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--region {text:?}: four whole numbers x,y,w,h"))?;
    match v[..] {
        [x, y, w, h] if w > 0 && h > 0 => Ok(Region { x, y, w, h }),
        _ => bail!("--region {text:?}: four whole numbers x,y,w,h, w and h at least 1"),
    }
}

/// Reads up to `n` frames of the mission's source.
fn read_frames(cfg: &TrackerProcessConfig, n: usize) -> anyhow::Result<Vec<VideoFrame>> {
    let mut src = match open_source(&cfg.source)? {
        OpenedSource::Live(src) | OpenedSource::Recording(src) => src,
        OpenedSource::Shm => bail!(
            "camera_tracker.source is shared memory: calibrate reads a camera or a \
             recording (a y4m, mjpeg or raw source)"
        ),
    };
    let mut frames = Vec::new();
    let mut frame = VideoFrame::default();
    while frames.len() < n && src.next_frame(&mut frame)? {
        frames.push(frame.clone());
    }
    if frames.is_empty() {
        bail!("the source gave no frame");
    }
    Ok(frames)
}

/// Proposes bounds, writes the preview and returns the proposal.
pub fn calibrate(cfg: &TrackerProcessConfig, req: &CalibrateRequest) -> anyhow::Result<Proposal> {
    let frames = read_frames(cfg, req.frames.max(1))?;
    let (w, h) = (frames[0].width, frames[0].height);
    let views: Vec<&[u8]> = frames.iter().map(|f| f.rgb.as_slice()).collect();
    let proposal = propose(&views, w, h, req.region)?;
    write_preview(&req.preview, &frames[0], &proposal)
        .with_context(|| format!("writing the mask preview {}", req.preview.display()))?;
    Ok(proposal)
}

/// The first frame, dimmed, with the pixels the bounds take in magenta.
fn write_preview(path: &Path, frame: &VideoFrame, p: &Proposal) -> anyhow::Result<()> {
    let mut mask = Vec::new();
    hsv_mask(&frame.rgb, &p.range, &mut mask);
    let mut rgb = frame.rgb.clone();
    for (px, &m) in rgb.chunks_exact_mut(3).zip(&mask) {
        if m == 1 {
            px.copy_from_slice(&[255, 0, 255]);
        } else {
            px.iter_mut().for_each(|c| *c /= 3);
        }
    }
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, frame.width as u32, frame.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header()?;
    writer.write_image_data(&rgb)?;
    writer.finish()?;
    Ok(())
}

/// The `[camera_tracker.tracker.hsv]` lines of `p`.
pub fn toml_lines(p: &Proposal) -> String {
    let r = p.range;
    format!(
        "[camera_tracker.tracker.hsv]\nhue_min_deg = {:.1}\nhue_max_deg = {:.1}\nsat_min = {:.2}\nval_min = {:.2}\n",
        r.hue_min_deg, r.hue_max_deg, r.sat_min, r.val_min
    )
}
