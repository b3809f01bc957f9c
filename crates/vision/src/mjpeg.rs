//! MJPEG: a webcam's JPEG frames decoded to RGB8 ([`JpegDecoder`], on zune-jpeg, a
//! maintained pure-Rust decoder; the standard Huffman tables webcams leave out of each frame
//! are supplied), and [`MjpegReplay`]: a recorded MJPEG stream (JPEG images
//! back to back, as `ffmpeg -f v4l2 -input_format mjpeg -i /dev/video0 -c copy -f mjpeg
//! out.mjpeg` writes) as a [`FrameSource`], stamped at a given frame rate.

use std::path::{Path, PathBuf};

use zune_jpeg::zune_core::colorspace::ColorSpace;
use zune_jpeg::zune_core::options::DecoderOptions;

use crate::source::{FrameSource, SourceError, VideoFrame};

/// Largest image decoded (a corrupt header must not allocate gigabytes).
const MAX_DIMENSION: usize = 4096;

/// Decodes JPEG images (a webcam's MJPEG frames) into RGB8 frames, reusing its buffer.
#[derive(Debug, Default)]
pub struct JpegDecoder {
    /// A frame with the marker that makes the decoder supply the standard tables.
    patched: Vec<u8>,
}

/// APP0 "AVI1": the marker of MJPEG frames, on which the decoder fills in the standard
/// Huffman tables (ITU T.81 K.3) a frame does not carry.
const AVI1: [u8; 9] = [0xFF, 0xE0, 0x00, 0x07, b'A', b'V', b'I', b'1', 0x00];

impl JpegDecoder {
    /// Decodes the JPEG image `data` into `frame` (size and RGB8 pixels); the error says
    /// what is wrong with it. A frame without Huffman tables (most webcams leave them out:
    /// MJPEG's tables are the standard ones) is decoded with the standard tables.
    pub fn decode(&mut self, data: &[u8], frame: &mut VideoFrame) -> Result<(), String> {
        let data = if carries_tables(data) {
            data
        } else {
            self.patched.clear();
            self.patched.extend_from_slice(&data[..2]);
            self.patched.extend_from_slice(&AVI1);
            self.patched.extend_from_slice(&data[2..]);
            &self.patched
        };
        let options = DecoderOptions::default()
            .jpeg_set_out_colorspace(ColorSpace::RGB)
            .set_max_width(MAX_DIMENSION)
            .set_max_height(MAX_DIMENSION);
        let mut decoder =
            zune_jpeg::JpegDecoder::new_with_options(std::io::Cursor::new(data), options);
        decoder.decode_headers().map_err(|e| e.to_string())?;
        let (w, h) = decoder
            .dimensions()
            .ok_or_else(|| "no image size in the headers".to_owned())?;
        let size = decoder
            .output_buffer_size()
            .ok_or_else(|| "no output size".to_owned())?;
        if size != w * h * 3 {
            return Err(format!("{w}×{h} does not decode to RGB ({size} bytes)"));
        }
        frame.rgb.resize(size, 0);
        decoder
            .decode_into(&mut frame.rgb)
            .map_err(|e| e.to_string())?;
        frame.width = w;
        frame.height = h;
        Ok(())
    }
}

/// Whether the header of `data` (the segments before its first scan) holds Huffman tables
/// or the MJPEG marker; a frame that is not JPEG at all counts as carrying them (the
/// decoder then says what is wrong).
fn carries_tables(data: &[u8]) -> bool {
    if data.get(..2) != Some(&[0xFF, 0xD8]) {
        return true;
    }
    let mut i = 2;
    while let (Some(&0xFF), Some(&marker)) = (data.get(i), data.get(i + 1)) {
        let Some(len) = data
            .get(i + 2..i + 4)
            .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
        else {
            return true;
        };
        match marker {
            0xC4 => return true,
            0xE0 if data.get(i + 4..i + 8) == Some(b"AVI1") => return true,
            0xDA => return false,
            _ => i += 2 + len,
        }
    }
    true
}

/// Where the JPEG image that starts at `data[0]` (its SOI marker) ends: the byte after its
/// EOI marker. Walks the marker segments by their lengths up to the scan, then the scan's
/// entropy-coded data (where a 0xFF byte is always followed by 0x00 or a restart marker),
/// so a 0xFF 0xD9 inside a segment is not taken for the end.
fn jpeg_end(data: &[u8]) -> Result<usize, String> {
    if data.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err("no JPEG start (FF D8)".into());
    }
    let mut i = 2;
    loop {
        // Markers may be padded with extra 0xFF bytes.
        while data.get(i) == Some(&0xFF) && data.get(i + 1) == Some(&0xFF) {
            i += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (data.get(i), data.get(i + 1)) else {
            return Err(format!("cut short or corrupt at byte {i}"));
        };
        match marker {
            0xD9 => return Ok(i + 2),
            // Standalone markers: no length.
            0x01 | 0xD0..=0xD7 => i += 2,
            _ => {
                let len = data
                    .get(i + 2..i + 4)
                    .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
                    .ok_or_else(|| format!("cut short at byte {i}"))?;
                if len < 2 {
                    return Err(format!("segment length {len} at byte {i}"));
                }
                i += 2 + len;
                if marker == 0xDA {
                    i = scan_end(data, i)
                        .ok_or_else(|| "cut short in the image data".to_owned())?;
                }
            }
        }
    }
}

/// The first marker after entropy-coded data starting at `i` (not a stuffed 0xFF 0x00 nor
/// a restart marker).
fn scan_end(data: &[u8], mut i: usize) -> Option<usize> {
    loop {
        let ff = i + data.get(i..)?.iter().position(|&b| b == 0xFF)?;
        match *data.get(ff + 1)? {
            0x00 | 0xD0..=0xD7 | 0xFF => i = ff + 1,
            _ => return Some(ff),
        }
    }
}

/// A recorded MJPEG stream, frame by frame, stamped `1/fps` apart.
#[derive(Debug)]
pub struct MjpegReplay {
    path: PathBuf,
    decoder: JpegDecoder,
    data: Vec<u8>,
    pos: usize,
    frame_ns: u64,
    seq: u64,
}

impl MjpegReplay {
    /// Opens `path` (read whole: a minute of 640×480 MJPEG is some 60 MB at most), whose
    /// frames were captured `fps` a second.
    pub fn open(path: &Path, fps: f64) -> Result<Self, SourceError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(SourceError::Format {
                path: path.to_owned(),
                reason: format!("frame rate {fps} is not a positive number"),
            });
        }
        let data = std::fs::read(path).map_err(|source| SourceError::Io {
            path: path.to_owned(),
            source,
        })?;
        if data.get(..2) != Some(&[0xFF, 0xD8]) {
            return Err(SourceError::Format {
                path: path.to_owned(),
                reason: "not an MJPEG stream (it does not start with a JPEG image)".into(),
            });
        }
        Ok(Self {
            path: path.to_owned(),
            decoder: JpegDecoder::default(),
            data,
            pos: 0,
            frame_ns: (1e9 / fps) as u64,
            seq: 0,
        })
    }
}

impl FrameSource for MjpegReplay {
    fn next_frame(&mut self, frame: &mut VideoFrame) -> Result<bool, SourceError> {
        let rest = &self.data[self.pos..];
        if rest.is_empty() {
            return Ok(false);
        }
        let bad = |reason: String| SourceError::Format {
            path: self.path.clone(),
            reason,
        };
        let seq = self.seq;
        let end = jpeg_end(rest).map_err(|e| bad(format!("frame {seq}: {e}")))?;
        let decoded = self.decoder.decode(&rest[..end], frame);
        decoded.map_err(|e| bad(format!("frame {seq}: {e}")))?;
        self.pos += end;
        frame.seq = seq;
        frame.stamp_ns = seq * self.frame_ns;
        self.seq += 1;
        Ok(true)
    }
}
