//! [`V4l2Camera`]: a V4L2 webcam (feature `v4l2`) as a [`FrameSource`], by memory-mapped
//! streaming I/O. The capture mode is negotiated: the camera's formats, sizes and frame
//! intervals are enumerated and [`choose_mode`] picks YUYV or MJPEG at the asked size and
//! rate (most webcams give 640×480 at 30 fps only as MJPEG), or refuses with what the
//! camera offers. Frames are converted (YUYV) or decoded (MJPEG) to RGB8. The kernel ABI
//! (videodev2.h, 64-bit) is written out here rather than generated, so the feature needs no
//! system library or bindgen; the struct sizes are checked at compile time against the
//! header's.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use crate::camera_mode::{choose_mode, ChosenMode, FormatChoice, OfferedMode, PixelCoding};
use crate::mjpeg::JpegDecoder;
use crate::source::{FrameSource, SourceError, VideoFrame};

const BUF_TYPE_VIDEO_CAPTURE: u32 = 1;
const MEMORY_MMAP: u32 = 1;
const FIELD_NONE: u32 = 1;
const CAP_VIDEO_CAPTURE: u32 = 0x1;
const CAP_STREAMING: u32 = 0x0400_0000;
/// `v4l2_frmsizetypes` / `v4l2_frmivaltypes`: one value (the others: a range).
const DISCRETE: u32 = 1;
/// Buffers queued in the driver.
const BUFFERS: u32 = 4;

#[repr(C)]
#[derive(Default)]
struct Capability {
    driver: [u8; 16],
    card: [u8; 32],
    bus_info: [u8; 32],
    version: u32,
    capabilities: u32,
    device_caps: u32,
    reserved: [u32; 3],
}

#[repr(C)]
#[derive(Default, Clone, Copy)]
struct PixFormat {
    width: u32,
    height: u32,
    pixelformat: u32,
    field: u32,
    bytesperline: u32,
    sizeimage: u32,
    colorspace: u32,
    private: u32,
    flags: u32,
    ycbcr_enc: u32,
    quantization: u32,
    xfer_func: u32,
}

/// `struct v4l2_format`: the union is 200 bytes, 8-aligned (it holds pointers).
#[repr(C)]
struct Format {
    kind: u32,
    _pad: u32,
    pix: PixFormat,
    _rest: [u8; 200 - std::mem::size_of::<PixFormat>()],
}

#[repr(C)]
#[derive(Default)]
struct RequestBuffers {
    count: u32,
    kind: u32,
    memory: u32,
    capabilities: u32,
    flags: u8,
    reserved: [u8; 3],
}

#[repr(C)]
#[derive(Default, Clone, Copy)]
struct Timecode {
    kind: u32,
    flags: u32,
    frames: u8,
    seconds: u8,
    minutes: u8,
    hours: u8,
    userbits: [u8; 4],
}

#[repr(C)]
#[derive(Default, Clone, Copy)]
struct Buffer {
    index: u32,
    kind: u32,
    bytesused: u32,
    flags: u32,
    field: u32,
    timestamp: libc::timeval,
    timecode: Timecode,
    sequence: u32,
    memory: u32,
    /// `union m`: the mmap offset (an `unsigned long` wide on 64-bit).
    offset: u64,
    length: u32,
    reserved2: u32,
    request_fd: i32,
}

impl Default for Format {
    fn default() -> Self {
        Self {
            kind: 0,
            _pad: 0,
            pix: PixFormat::default(),
            _rest: [0; 200 - std::mem::size_of::<PixFormat>()],
        }
    }
}

/// `struct v4l2_fmtdesc`.
#[repr(C)]
#[derive(Default)]
struct FmtDesc {
    index: u32,
    kind: u32,
    flags: u32,
    description: [u8; 32],
    pixelformat: u32,
    mbus_code: u32,
    reserved: [u32; 3],
}

/// `struct v4l2_frmsizeenum`: `sizes` is the union (discrete: width, height; stepwise:
/// min, max, step of the width, then of the height).
#[repr(C)]
#[derive(Default)]
struct FrmSizeEnum {
    index: u32,
    pixel_format: u32,
    kind: u32,
    sizes: [u32; 6],
    reserved: [u32; 2],
}

/// `struct v4l2_frmivalenum`: `ival` is the union (discrete: numerator, denominator;
/// stepwise: min, max and step as fractions).
#[repr(C)]
#[derive(Default)]
struct FrmIvalEnum {
    index: u32,
    pixel_format: u32,
    width: u32,
    height: u32,
    kind: u32,
    ival: [u32; 6],
    reserved: [u32; 2],
}

/// `struct v4l2_streamparm` with its capture member (`struct v4l2_captureparm`).
#[repr(C)]
struct StreamParm {
    kind: u32,
    capability: u32,
    capturemode: u32,
    timeperframe: [u32; 2],
    extendedmode: u32,
    readbuffers: u32,
    reserved: [u32; 4],
    _rest: [u8; 200 - 40],
}

impl Default for StreamParm {
    fn default() -> Self {
        Self {
            kind: BUF_TYPE_VIDEO_CAPTURE,
            capability: 0,
            capturemode: 0,
            timeperframe: [0; 2],
            extendedmode: 0,
            readbuffers: 0,
            reserved: [0; 4],
            _rest: [0; 200 - 40],
        }
    }
}

// The kernel's sizes (x86-64 / aarch64), which the ioctl numbers below encode too.
const _: () = assert!(std::mem::size_of::<FmtDesc>() == 64);
const _: () = assert!(std::mem::size_of::<FrmSizeEnum>() == 44);
const _: () = assert!(std::mem::size_of::<FrmIvalEnum>() == 52);
const _: () = assert!(std::mem::size_of::<StreamParm>() == 204);
const _: () = assert!(std::mem::size_of::<Capability>() == 104);
const _: () = assert!(std::mem::size_of::<Format>() == 208);
const _: () = assert!(std::mem::size_of::<RequestBuffers>() == 20);
const _: () = assert!(std::mem::size_of::<Buffer>() == 88);

const fn iowr(nr: u64, size: usize) -> u64 {
    (3 << 30) | ((size as u64) << 16) | (0x56 << 8) | nr
}
const VIDIOC_QUERYCAP: u64 = (2 << 30) | (104 << 16) | (0x56 << 8);
const VIDIOC_ENUM_FMT: u64 = iowr(2, 64);
const VIDIOC_S_FMT: u64 = iowr(5, 208);
const VIDIOC_S_PARM: u64 = iowr(22, 204);
const VIDIOC_ENUM_FRAMESIZES: u64 = iowr(74, 44);
const VIDIOC_ENUM_FRAMEINTERVALS: u64 = iowr(75, 52);
const VIDIOC_REQBUFS: u64 = iowr(8, 20);
const VIDIOC_QUERYBUF: u64 = iowr(9, 88);
const VIDIOC_QBUF: u64 = iowr(15, 88);
const VIDIOC_DQBUF: u64 = iowr(17, 88);
const VIDIOC_STREAMON: u64 = (1 << 30) | (4 << 16) | (0x56 << 8) | 18;
const VIDIOC_STREAMOFF: u64 = (1 << 30) | (4 << 16) | (0x56 << 8) | 19;

struct Mapping {
    ptr: *mut libc::c_void,
    len: usize,
}

/// An open V4L2 capture device, streaming.
pub struct V4l2Camera {
    path: PathBuf,
    fd: libc::c_int,
    mode: ChosenMode,
    decoder: JpegDecoder,
    maps: Vec<Mapping>,
    seq: u64,
}

impl std::fmt::Debug for V4l2Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Camera")
            .field("path", &self.path)
            .field("mode", &self.mode)
            .finish()
    }
}

fn os_error(path: &Path, what: &str) -> SourceError {
    SourceError::Format {
        path: path.to_owned(),
        reason: format!("{what}: {}", std::io::Error::last_os_error()),
    }
}

/// `ioctl` retried on EINTR.
///
/// # Safety
/// `arg` must point to the struct that `request` expects.
unsafe fn xioctl<T>(fd: libc::c_int, request: u64, arg: *mut T) -> libc::c_int {
    loop {
        // SAFETY: forwarded from the caller.
        let r = unsafe { libc::ioctl(fd, request as _, arg) };
        if r != -1 || std::io::Error::last_os_error().raw_os_error() != Some(libc::EINTR) {
            return r;
        }
    }
}

impl V4l2Camera {
    /// Opens `device` (e.g. `/dev/video0`) for `width × height` at `fps` frames a second or
    /// more in the `format` asked (`Auto`: YUYV if the camera gives the size and rate in it,
    /// else MJPEG), and starts streaming. The error of a mode the camera lacks lists what it
    /// offers.
    pub fn open(
        device: &Path,
        (width, height): (usize, usize),
        fps: f64,
        format: FormatChoice,
    ) -> Result<Self, SourceError> {
        let c = CString::new(device.as_os_str().as_encoded_bytes()).map_err(|_| {
            SourceError::Format {
                path: device.to_owned(),
                reason: "device path contains a NUL byte".into(),
            }
        })?;
        // SAFETY: a valid C string; the flags are plain constants.
        let fd = unsafe {
            libc::open(
                c.as_ptr(),
                libc::O_RDWR | libc::O_NONBLOCK | libc::O_CLOEXEC,
            )
        };
        if fd < 0 {
            return Err(SourceError::Io {
                path: device.to_owned(),
                source: std::io::Error::last_os_error(),
            });
        }
        // From here on, Drop closes fd and unmaps what was mapped.
        let mut cam = Self {
            path: device.to_owned(),
            fd,
            mode: ChosenMode {
                coding: PixelCoding::Yuyv,
                width,
                height,
                interval: (1, 30),
            },
            decoder: JpegDecoder::default(),
            maps: Vec::new(),
            seq: 0,
        };
        cam.check_capture(device)?;
        let offer = cam.offer((width, height), fps);
        cam.mode = choose_mode(&offer, (width, height), fps, format).map_err(|reason| {
            SourceError::Format {
                path: device.to_owned(),
                reason,
            }
        })?;
        cam.set_format(device)?;
        cam.set_rate();
        cam.map_buffers(device)?;
        let mut kind = BUF_TYPE_VIDEO_CAPTURE as libc::c_int;
        // SAFETY: STREAMON takes the buffer type as an int.
        if unsafe { xioctl(fd, VIDIOC_STREAMON, &mut kind) } < 0 {
            return Err(os_error(device, "starting the stream (VIDIOC_STREAMON)"));
        }
        Ok(cam)
    }

    /// The mode it captures in (format, size, frame interval as the driver set it).
    pub fn mode(&self) -> ChosenMode {
        self.mode
    }

    /// Checks that the device captures and streams.
    fn check_capture(&self, device: &Path) -> Result<(), SourceError> {
        let mut cap = Capability::default();
        // SAFETY: QUERYCAP fills a v4l2_capability.
        if unsafe { xioctl(self.fd, VIDIOC_QUERYCAP, &mut cap) } < 0 {
            return Err(os_error(device, "not a V4L2 device (VIDIOC_QUERYCAP)"));
        }
        let caps = if cap.device_caps != 0 {
            cap.device_caps
        } else {
            cap.capabilities
        };
        if caps & CAP_VIDEO_CAPTURE == 0 || caps & CAP_STREAMING == 0 {
            return Err(SourceError::Format {
                path: device.to_owned(),
                reason: "not a streaming video capture device".into(),
            });
        }
        Ok(())
    }

    /// Every format the camera lists, at each of its sizes (a size range: `want`, if it
    /// lies on it), with the frame intervals of each.
    fn offer(&self, want: (usize, usize), want_fps: f64) -> Vec<OfferedMode> {
        let mut offer = Vec::new();
        for index in 0..256 {
            let mut d = FmtDesc {
                index,
                kind: BUF_TYPE_VIDEO_CAPTURE,
                ..Default::default()
            };
            // SAFETY: ENUM_FMT fills a v4l2_fmtdesc; it fails past the last format.
            if unsafe { xioctl(self.fd, VIDIOC_ENUM_FMT, &mut d) } < 0 {
                break;
            }
            for (width, height) in self.sizes(d.pixelformat, want) {
                offer.push(OfferedMode {
                    fourcc: d.pixelformat,
                    width,
                    height,
                    intervals: self.intervals(d.pixelformat, (width, height), want_fps),
                });
            }
        }
        offer
    }

    fn sizes(&self, fourcc: u32, want: (usize, usize)) -> Vec<(usize, usize)> {
        let mut sizes = Vec::new();
        for index in 0..256 {
            let mut e = FrmSizeEnum {
                index,
                pixel_format: fourcc,
                ..Default::default()
            };
            // SAFETY: ENUM_FRAMESIZES fills a v4l2_frmsizeenum; it fails past the last.
            if unsafe { xioctl(self.fd, VIDIOC_ENUM_FRAMESIZES, &mut e) } < 0 {
                break;
            }
            if e.kind == DISCRETE {
                sizes.push((e.sizes[0] as usize, e.sizes[1] as usize));
                continue;
            }
            // A range (the only entry): the wanted size if it lies on it.
            let [min_w, max_w, step_w, min_h, max_h, step_h] = e.sizes.map(|v| v as usize);
            let on = |v: usize, min: usize, max: usize, step: usize| {
                (min..=max).contains(&v) && (v - min).is_multiple_of(step.max(1))
            };
            if on(want.0, min_w, max_w, step_w) && on(want.1, min_h, max_h, step_h) {
                sizes.push(want);
            }
            break;
        }
        sizes
    }

    fn intervals(&self, fourcc: u32, (w, h): (usize, usize), want_fps: f64) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        let asked = (1000, (want_fps * 1000.0).round() as u32);
        for index in 0..256 {
            let mut e = FrmIvalEnum {
                index,
                pixel_format: fourcc,
                width: w as u32,
                height: h as u32,
                ..Default::default()
            };
            // SAFETY: ENUM_FRAMEINTERVALS fills a v4l2_frmivalenum; it fails past the last.
            if unsafe { xioctl(self.fd, VIDIOC_ENUM_FRAMEINTERVALS, &mut e) } < 0 {
                break;
            }
            if e.kind == DISCRETE {
                out.push((e.ival[0], e.ival[1]));
                continue;
            }
            // A range of intervals (the only entry): its ends, and the asked rate within it.
            let (fastest, slowest) = ((e.ival[0], e.ival[1]), (e.ival[2], e.ival[3]));
            let secs = |(n, d): (u32, u32)| f64::from(n) / f64::from(d.max(1));
            out.extend([fastest, slowest]);
            if (secs(fastest)..=secs(slowest)).contains(&(1.0 / want_fps)) {
                out.push(asked);
            }
            break;
        }
        if out.is_empty() {
            // A driver that lists no intervals sets none either: the rate is its own (what
            // it delivers is in the frames' timestamps).
            out.push(asked);
        }
        out
    }

    /// Sets the chosen format and size; the driver must take them as they are.
    fn set_format(&self, device: &Path) -> Result<(), SourceError> {
        let m = self.mode;
        let mut fmt = Format {
            kind: BUF_TYPE_VIDEO_CAPTURE,
            pix: PixFormat {
                width: m.width as u32,
                height: m.height as u32,
                pixelformat: m.coding.fourcc(),
                field: FIELD_NONE,
                ..Default::default()
            },
            ..Default::default()
        };
        // SAFETY: S_FMT takes a v4l2_format.
        if unsafe { xioctl(self.fd, VIDIOC_S_FMT, &mut fmt) } < 0 {
            return Err(os_error(device, "setting the format (VIDIOC_S_FMT)"));
        }
        if fmt.pix.pixelformat != m.coding.fourcc()
            || fmt.pix.width as usize != m.width
            || fmt.pix.height as usize != m.height
        {
            return Err(SourceError::Format {
                path: device.to_owned(),
                reason: format!(
                    "the camera listed {:?} {}×{} but set {}×{} {:?}",
                    m.coding,
                    m.width,
                    m.height,
                    fmt.pix.width,
                    fmt.pix.height,
                    String::from_utf8_lossy(&fmt.pix.pixelformat.to_le_bytes())
                ),
            });
        }
        Ok(())
    }

    /// Asks for the chosen frame interval, and keeps the one the driver set (a driver
    /// without the ioctl keeps its own rate).
    fn set_rate(&mut self) {
        let mut parm = StreamParm {
            timeperframe: [self.mode.interval.0, self.mode.interval.1],
            ..StreamParm::default()
        };
        // SAFETY: S_PARM takes a v4l2_streamparm.
        if unsafe { xioctl(self.fd, VIDIOC_S_PARM, &mut parm) } == 0
            && parm.timeperframe[0] != 0
            && parm.timeperframe[1] != 0
        {
            self.mode.interval = (parm.timeperframe[0], parm.timeperframe[1]);
        }
    }

    /// Requests the driver's buffers, maps each (read-only) and queues it.
    fn map_buffers(&mut self, device: &Path) -> Result<(), SourceError> {
        let fd = self.fd;
        let mut req = RequestBuffers {
            count: BUFFERS,
            kind: BUF_TYPE_VIDEO_CAPTURE,
            memory: MEMORY_MMAP,
            ..Default::default()
        };
        // SAFETY: REQBUFS takes a v4l2_requestbuffers.
        if unsafe { xioctl(fd, VIDIOC_REQBUFS, &mut req) } < 0 || req.count == 0 {
            return Err(os_error(device, "requesting buffers (VIDIOC_REQBUFS)"));
        }
        for index in 0..req.count {
            let mut buf = Buffer {
                index,
                kind: BUF_TYPE_VIDEO_CAPTURE,
                memory: MEMORY_MMAP,
                ..Default::default()
            };
            // SAFETY: QUERYBUF takes a v4l2_buffer.
            if unsafe { xioctl(fd, VIDIOC_QUERYBUF, &mut buf) } < 0 {
                return Err(os_error(device, "querying a buffer (VIDIOC_QUERYBUF)"));
            }
            // SAFETY: mapping the driver's buffer at the offset it gave, shared, read-only.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    buf.length as usize,
                    libc::PROT_READ,
                    libc::MAP_SHARED,
                    fd,
                    buf.offset as libc::off_t,
                )
            };
            if ptr == libc::MAP_FAILED {
                return Err(os_error(device, "mapping a buffer"));
            }
            self.maps.push(Mapping {
                ptr,
                len: buf.length as usize,
            });
            // SAFETY: QBUF takes the v4l2_buffer just queried.
            if unsafe { xioctl(fd, VIDIOC_QBUF, &mut buf) } < 0 {
                return Err(os_error(device, "queueing a buffer (VIDIOC_QBUF)"));
            }
        }
        Ok(())
    }
}

/// YUYV (4:2:2, video levels) → RGB8.
fn yuyv_to_rgb(yuyv: &[u8], rgb: &mut [u8]) {
    for (px, out) in yuyv.chunks_exact(4).zip(rgb.chunks_exact_mut(6)) {
        let (u, v) = (f32::from(px[1]) - 128.0, f32::from(px[3]) - 128.0);
        for (k, y) in [px[0], px[2]].into_iter().enumerate() {
            let y = (f32::from(y) - 16.0) * (255.0 / 219.0);
            let (cb, cr) = (u * (255.0 / 224.0), v * (255.0 / 224.0));
            let c = |x: f32| x.round().clamp(0.0, 255.0) as u8;
            out[3 * k] = c(y + 1.402 * cr);
            out[3 * k + 1] = c(y - 0.344_136 * cb - 0.714_136 * cr);
            out[3 * k + 2] = c(y + 1.772 * cb);
        }
    }
}

impl FrameSource for V4l2Camera {
    /// Waits up to 2 s for the next frame; a camera that stops delivering is an error.
    fn next_frame(&mut self, frame: &mut VideoFrame) -> Result<bool, SourceError> {
        let mut pfd = libc::pollfd {
            fd: self.fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        let r = unsafe { libc::poll(&mut pfd, 1, 2000) };
        if r == 0 {
            return Err(SourceError::Format {
                path: self.path.clone(),
                reason: "no frame for 2 s".into(),
            });
        }
        if r < 0 {
            return Err(os_error(&self.path, "waiting for a frame"));
        }
        let mut buf = Buffer {
            kind: BUF_TYPE_VIDEO_CAPTURE,
            memory: MEMORY_MMAP,
            ..Default::default()
        };
        // SAFETY: DQBUF fills a v4l2_buffer.
        if unsafe { xioctl(self.fd, VIDIOC_DQBUF, &mut buf) } < 0 {
            return Err(os_error(&self.path, "dequeueing a frame (VIDIOC_DQBUF)"));
        }
        let (w, h) = (self.mode.width, self.mode.height);
        let map = self
            .maps
            .get(buf.index as usize)
            .ok_or_else(|| SourceError::Format {
                path: self.path.clone(),
                reason: format!("driver returned unknown buffer {}", buf.index),
            })?;
        let used = (buf.bytesused as usize).min(map.len);
        // SAFETY: the mapping is `map.len` readable bytes and the driver hands the buffer to
        // us until it is queued again below.
        let data = unsafe { std::slice::from_raw_parts(map.ptr as *const u8, used) };
        let decoded = match self.mode.coding {
            PixelCoding::Yuyv if data.len() >= w * h * 2 => {
                frame.width = w;
                frame.height = h;
                frame.rgb.resize(w * h * 3, 0);
                yuyv_to_rgb(&data[..w * h * 2], &mut frame.rgb);
                Ok(())
            }
            PixelCoding::Yuyv => Err(format!("short frame: {used} of {} bytes", w * h * 2)),
            PixelCoding::Mjpeg => self.decoder.decode(data, frame).and_then(|()| {
                if (frame.width, frame.height) == (w, h) {
                    Ok(())
                } else {
                    Err(format!(
                        "a {}×{} JPEG frame from a {w}×{h} stream",
                        frame.width, frame.height
                    ))
                }
            }),
        };
        // Capture time on the monotonic clock (the driver's timestamps usually are).
        frame.stamp_ns =
            buf.timestamp.tv_sec as u64 * 1_000_000_000 + buf.timestamp.tv_usec as u64 * 1000;
        frame.seq = self.seq;
        self.seq += 1;
        // SAFETY: requeue the buffer just dequeued.
        if unsafe { xioctl(self.fd, VIDIOC_QBUF, &mut buf) } < 0 {
            return Err(os_error(&self.path, "requeueing a frame (VIDIOC_QBUF)"));
        }
        decoded.map_err(|reason| SourceError::Format {
            path: self.path.clone(),
            reason,
        })?;
        Ok(true)
    }
}

impl Drop for V4l2Camera {
    fn drop(&mut self) {
        let mut kind = BUF_TYPE_VIDEO_CAPTURE as libc::c_int;
        // SAFETY: stopping our own stream, unmapping our own mappings, closing our fd.
        unsafe {
            xioctl(self.fd, VIDIOC_STREAMOFF, &mut kind);
            for m in &self.maps {
                libc::munmap(m.ptr, m.len);
            }
            libc::close(self.fd);
        }
    }
}
