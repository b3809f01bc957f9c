//! Frame sources behind one interface: [`Y4mReplay`] (YUV4MPEG2 files, 4:2:0 or 4:4:4) and
//! [`RawReplay`] (packed RGB8 frames with a file of timestamps). A V4L2 camera and the
//! simulator's renderer implement [`FrameSource`] in the camera_tracker process.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// One frame: packed RGB8, top row first.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VideoFrame {
    /// Sequence number from the source (0, 1, …).
    pub seq: u64,
    /// Capture time in ns, on the source's clock (replays: from the file).
    pub stamp_ns: u64,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
}

/// Something frames come from.
pub trait FrameSource {
    /// Fills `frame` with the next frame; `false` at the end of the stream.
    fn next_frame(&mut self, frame: &mut VideoFrame) -> Result<bool, SourceError>;
}

/// A frame source failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SourceError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not what it claims to be.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> SourceError + '_ {
    move |source| SourceError::Io {
        path: path.to_owned(),
        source,
    }
}

fn format(path: &Path, reason: impl Into<String>) -> SourceError {
    SourceError::Format {
        path: path.to_owned(),
        reason: reason.into(),
    }
}

/// Largest frame a replay accepts (keeps a corrupt header from allocating gigabytes).
const MAX_PIXELS: usize = 4096 * 4096;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Chroma {
    /// 4:2:0, full-range (JPEG) levels.
    C420Full,
    /// 4:2:0, video (16–235) levels.
    C420Video,
    /// 4:4:4, video levels.
    C444,
}

/// A YUV4MPEG2 file, frame by frame, timestamps from its frame rate.
#[derive(Debug)]
pub struct Y4mReplay {
    path: PathBuf,
    reader: BufReader<File>,
    width: usize,
    height: usize,
    chroma: Chroma,
    frame_ns: u64,
    seq: u64,
    planes: Vec<u8>,
}

impl Y4mReplay {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, SourceError> {
        let mut reader = BufReader::new(File::open(path).map_err(io(path))?);
        let mut header = Vec::new();
        reader
            .by_ref()
            .take(1024)
            .read_until(b'\n', &mut header)
            .map_err(io(path))?;
        let text = std::str::from_utf8(&header)
            .ok()
            .and_then(|t| t.strip_suffix('\n'))
            .ok_or_else(|| format(path, "no YUV4MPEG2 header line"))?;
        let mut words = text.split(' ');
        if words.next() != Some("YUV4MPEG2") {
            return Err(format(path, "not a YUV4MPEG2 file"));
        }
        let (mut width, mut height, mut chroma, mut fps) = (0, 0, Chroma::C420Video, (30, 1));
        for w in words {
            let (tag, value) = w.split_at(w.len().min(1));
            let bad = || format(path, format!("bad header field {w:?}"));
            match tag {
                "W" => width = value.parse().map_err(|_| bad())?,
                "H" => height = value.parse().map_err(|_| bad())?,
                "F" => {
                    let (n, d) = value.split_once(':').ok_or_else(bad)?;
                    fps = (
                        n.parse::<u64>().map_err(|_| bad())?,
                        d.parse::<u64>().map_err(|_| bad())?,
                    );
                }
                "C" => {
                    chroma = match value {
                        "420jpeg" => Chroma::C420Full,
                        "420" | "420paldv" | "420mpeg2" => Chroma::C420Video,
                        "444" => Chroma::C444,
                        _ => return Err(format(path, format!("colour space C{value} not supported (420jpeg, 420, 420paldv, 420mpeg2, 444)"))),
                    }
                }
                _ => {}
            }
        }
        if width == 0 || height == 0 || width * height > MAX_PIXELS || fps.0 == 0 || fps.1 == 0 {
            return Err(format(
                path,
                format!(
                    "frame size {width}×{height} at {}/{} fps is not usable",
                    fps.0, fps.1
                ),
            ));
        }
        if chroma != Chroma::C444 && (width % 2 != 0 || height % 2 != 0) {
            return Err(format(path, "4:2:0 needs an even width and height"));
        }
        Ok(Self {
            path: path.to_owned(),
            reader,
            width,
            height,
            chroma,
            frame_ns: 1_000_000_000 * fps.1 / fps.0,
            seq: 0,
            planes: Vec::new(),
        })
    }
}

/// BT.601 YCbCr → RGB8; `full`: JPEG levels (0–255), else video levels (16–235).
fn ycbcr_to_rgb(y: u8, cb: u8, cr: u8, full: bool) -> [u8; 3] {
    let (y, cb, cr) = (f32::from(y), f32::from(cb) - 128.0, f32::from(cr) - 128.0);
    let (y, k) = if full {
        (y, 1.0)
    } else {
        ((y - 16.0) * (255.0 / 219.0), 255.0 / 224.0)
    };
    let (cb, cr) = (cb * k, cr * k);
    let c = |v: f32| v.round().clamp(0.0, 255.0) as u8;
    [
        c(y + 1.402 * cr),
        c(y - 0.344_136 * cb - 0.714_136 * cr),
        c(y + 1.772 * cb),
    ]
}

impl FrameSource for Y4mReplay {
    fn next_frame(&mut self, frame: &mut VideoFrame) -> Result<bool, SourceError> {
        let path = self.path.clone();
        let mut marker = Vec::new();
        let n = self
            .reader
            .by_ref()
            .take(256)
            .read_until(b'\n', &mut marker)
            .map_err(io(&path))?;
        if n == 0 {
            return Ok(false);
        }
        if !marker.starts_with(b"FRAME") {
            return Err(format(
                &path,
                format!("frame {}: no FRAME marker", self.seq),
            ));
        }
        let (w, h) = (self.width, self.height);
        let chroma_len = match self.chroma {
            Chroma::C444 => w * h,
            _ => (w / 2) * (h / 2),
        };
        self.planes.resize(w * h + 2 * chroma_len, 0);
        self.reader.read_exact(&mut self.planes).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                format(&path, format!("frame {} is cut short", self.seq))
            } else {
                io(&path)(e)
            }
        })?;
        let (yp, rest) = self.planes.split_at(w * h);
        let (cbp, crp) = rest.split_at(chroma_len);
        frame.width = w;
        frame.height = h;
        frame.rgb.resize(w * h * 3, 0);
        let full = self.chroma == Chroma::C420Full;
        for y in 0..h {
            for x in 0..w {
                let c = match self.chroma {
                    Chroma::C444 => y * w + x,
                    _ => (y / 2) * (w / 2) + x / 2,
                };
                let rgb = ycbcr_to_rgb(yp[y * w + x], cbp[c], crp[c], full);
                frame.rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&rgb);
            }
        }
        frame.seq = self.seq;
        frame.stamp_ns = self.seq * self.frame_ns;
        self.seq += 1;
        Ok(true)
    }
}

/// Packed RGB8 frames back to back in one file, with a text file of one capture time (ns)
/// per frame.
#[derive(Debug)]
pub struct RawReplay {
    path: PathBuf,
    reader: BufReader<File>,
    stamps: Vec<u64>,
    width: usize,
    height: usize,
    seq: u64,
}

impl RawReplay {
    /// Opens the frames at `path` (`width × height`) and their timestamps.
    pub fn open(
        path: &Path,
        width: usize,
        height: usize,
        timestamps: &Path,
    ) -> Result<Self, SourceError> {
        if width == 0 || height == 0 || width * height > MAX_PIXELS {
            return Err(format(
                path,
                format!("frame size {width}×{height} is not usable"),
            ));
        }
        let text = std::fs::read_to_string(timestamps).map_err(io(timestamps))?;
        let stamps = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                l.trim().parse::<u64>().map_err(|_| {
                    format(
                        timestamps,
                        format!("line {}: {l:?} is not a time in ns", i + 1),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let reader = BufReader::new(File::open(path).map_err(io(path))?);
        Ok(Self {
            path: path.to_owned(),
            reader,
            stamps,
            width,
            height,
            seq: 0,
        })
    }
}

impl FrameSource for RawReplay {
    fn next_frame(&mut self, frame: &mut VideoFrame) -> Result<bool, SourceError> {
        let n = self.width * self.height * 3;
        frame.rgb.resize(n, 0);
        let mut filled = 0;
        while filled < n {
            match self.reader.read(&mut frame.rgb[filled..]) {
                Ok(0) if filled == 0 => return Ok(false),
                Ok(0) => {
                    return Err(format(
                        &self.path,
                        format!("frame {} is cut short ({filled} of {n} bytes)", self.seq),
                    ))
                }
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io(&self.path)(e)),
            }
        }
        let stamp = self.stamps.get(self.seq as usize).copied().ok_or_else(|| {
            format(
                &self.path,
                format!(
                    "frame {} has no timestamp (the file has {})",
                    self.seq,
                    self.stamps.len()
                ),
            )
        })?;
        frame.width = self.width;
        frame.height = self.height;
        frame.seq = self.seq;
        frame.stamp_ns = stamp;
        self.seq += 1;
        Ok(true)
    }
}
