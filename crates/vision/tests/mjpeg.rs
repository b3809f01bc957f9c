//! MJPEG: a recorded stream of webcam-like JPEG frames replays frame by frame at its rate,
//! frames without Huffman tables (as webcams send them) decode, a marker-like byte pair
//! inside a segment is not taken for a frame's end, and a cut stream is a clear error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use vision::{FrameSource, JpegDecoder, MjpegReplay, VideoFrame};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lft_mjpeg_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const W: usize = 64;
const H: usize = 48;

/// A frame: a horizontal gradient, brighter with `k`, and a red square.
fn pixels(k: u8) -> Vec<u8> {
    let mut rgb = Vec::with_capacity(W * H * 3);
    for y in 0..H {
        for x in 0..W {
            let red = (20..36).contains(&x) && (16..32).contains(&y);
            let g = (x * 2) as u8 + 10 * k;
            let px = if red { [230, 30, 30] } else { [g, g, g] };
            rgb.extend_from_slice(&px);
        }
    }
    rgb
}

fn jpeg(rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, 90)
        .encode(rgb, W as u16, H as u16, jpeg_encoder::ColorType::Rgb)
        .unwrap();
    out
}

/// The segments of a JPEG up to its scan, each (marker, start, end), the scan's start.
fn segments(j: &[u8]) -> (Vec<(u8, usize, usize)>, usize) {
    let (mut segs, mut i) = (Vec::new(), 2);
    loop {
        let marker = j[i + 1];
        let len = usize::from(u16::from_be_bytes([j[i + 2], j[i + 3]]));
        if marker == 0xDA {
            return (segs, i);
        }
        segs.push((marker, i, i + 2 + len));
        i += 2 + len;
    }
}

/// `j` without its Huffman tables (DHT segments), as most webcams send MJPEG.
fn without_huffman_tables(j: &[u8]) -> Vec<u8> {
    let (segs, _) = segments(j);
    let mut out = j.to_vec();
    for &(marker, start, end) in segs.iter().rev() {
        if marker == 0xC4 {
            out.drain(start..end);
        }
    }
    out
}

fn close(a: &[u8], b: &[u8], tolerance: u8) -> bool {
    a.iter().zip(b).all(|(x, y)| x.abs_diff(*y) <= tolerance)
}

#[test]
fn a_recorded_stream_replays_each_frame_at_its_rate() {
    let dir = tmp("stream");
    let path = dir.join("clip.mjpeg");
    let originals: Vec<Vec<u8>> = (0..3).map(pixels).collect();
    let stream: Vec<u8> = originals.iter().flat_map(|p| jpeg(p)).collect();
    std::fs::write(&path, &stream).unwrap();
    let mut src = MjpegReplay::open(&path, 30.0).unwrap();
    let mut frame = VideoFrame::default();
    for (n, original) in originals.iter().enumerate() {
        assert!(src.next_frame(&mut frame).unwrap());
        assert_eq!((frame.width, frame.height, frame.seq), (W, H, n as u64));
        assert_eq!(frame.stamp_ns, n as u64 * 33_333_333);
        assert!(
            close(&frame.rgb, original, 40),
            "frame {n} decodes to its pixels"
        );
        let at = (24 * W + 28) * 3;
        assert!(
            frame.rgb[at] > 180 && frame.rgb[at + 1] < 80,
            "the red square"
        );
    }
    assert!(!src.next_frame(&mut frame).unwrap(), "then the end");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn webcam_frames_without_huffman_tables_decode_like_the_full_frame() {
    let full = jpeg(&pixels(1));
    let bare = without_huffman_tables(&full);
    assert!(bare.len() < full.len(), "the tables were taken out");
    let (mut a, mut b) = (VideoFrame::default(), VideoFrame::default());
    let mut decoder = JpegDecoder::default();
    decoder.decode(&full, &mut a).unwrap();
    decoder.decode(&bare, &mut b).unwrap();
    assert_eq!((b.width, b.height), (W, H));
    assert_eq!(a.rgb, b.rgb);
}

#[test]
fn an_end_marker_inside_a_segment_does_not_end_the_frame() {
    let dir = tmp("comment");
    let path = dir.join("clip.mjpeg");
    // A comment segment holding FF D9 right after the start of the first frame.
    let mut first = jpeg(&pixels(0));
    let comment = [0xFF, 0xFE, 0x00, 0x06, b'a', 0xFF, 0xD9, b'b'];
    first.splice(2..2, comment);
    let stream = [first, jpeg(&pixels(2))].concat();
    std::fs::write(&path, &stream).unwrap();
    let mut src = MjpegReplay::open(&path, 25.0).unwrap();
    let mut frame = VideoFrame::default();
    assert!(src.next_frame(&mut frame).unwrap());
    assert!(src.next_frame(&mut frame).unwrap());
    assert!(
        close(&frame.rgb, &pixels(2), 40),
        "the second frame is the second image"
    );
    assert_eq!(frame.stamp_ns, 40_000_000);
    assert!(!src.next_frame(&mut frame).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cut_or_foreign_stream_is_an_error_naming_the_file_and_frame() {
    let dir = tmp("cut");
    let path = dir.join("clip.mjpeg");
    let stream = [jpeg(&pixels(0)), jpeg(&pixels(1))].concat();
    std::fs::write(&path, &stream[..stream.len() - 40]).unwrap();
    let mut src = MjpegReplay::open(&path, 30.0).unwrap();
    let mut frame = VideoFrame::default();
    assert!(src.next_frame(&mut frame).unwrap());
    let e = src.next_frame(&mut frame).unwrap_err().to_string();
    assert!(e.contains("clip.mjpeg") && e.contains("frame 1"), "{e}");
    std::fs::write(&path, b"YUV4MPEG2 W8 H8\n").unwrap();
    let e = MjpegReplay::open(&path, 30.0).unwrap_err().to_string();
    assert!(e.contains("not an MJPEG stream"), "{e}");
    std::fs::write(&path, &stream).unwrap();
    assert!(MjpegReplay::open(&path, 0.0).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
