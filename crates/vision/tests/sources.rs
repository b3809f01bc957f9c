//! Frame replays: what is written is read back, and broken files are named, not panicked on.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use vision::{FrameSource, RawReplay, SourceError, VideoFrame, Y4mReplay};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lft_vision_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_y4m_444_file_replays_its_pixels_and_frame_times() {
    let dir = tmp("y4m");
    let path = dir.join("a.y4m");
    let (w, h) = (8usize, 4usize);
    let mut bytes = format!("YUV4MPEG2 W{w} H{h} F25:1 Ip A1:1 C444\n").into_bytes();
    for f in 0..3u8 {
        bytes.extend_from_slice(b"FRAME\n");
        bytes.extend(std::iter::repeat_n(16 + 10 * f, w * h)); // Y (video levels)
        bytes.extend(std::iter::repeat_n(128, 2 * w * h)); // grey chroma
    }
    std::fs::write(&path, &bytes).unwrap();
    let mut src = Y4mReplay::open(&path).unwrap();
    let mut frame = VideoFrame::default();
    let mut n = 0;
    while src.next_frame(&mut frame).unwrap() {
        assert_eq!((frame.width, frame.height, frame.seq), (w, h, n));
        assert_eq!(frame.stamp_ns, n * 40_000_000);
        let expect = ((10.0 * n as f32) * 255.0 / 219.0).round() as u8;
        assert!(frame.rgb.iter().all(|&v| v == expect), "frame {n}");
        n += 1;
    }
    assert_eq!(n, 3);
    // Cut short: the error names the file and the frame.
    std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
    let mut src = Y4mReplay::open(&path).unwrap();
    src.next_frame(&mut frame).unwrap();
    src.next_frame(&mut frame).unwrap();
    let e = src.next_frame(&mut frame).unwrap_err().to_string();
    assert!(e.contains("a.y4m") && e.contains("frame 2"), "{e}");
    std::fs::write(&path, b"P6 8 4 255\n").unwrap();
    assert!(matches!(
        Y4mReplay::open(&path),
        Err(SourceError::Format { .. })
    ));
    std::fs::write(&path, b"YUV4MPEG2 W100000 H100000 F30:1\n").unwrap();
    assert!(Y4mReplay::open(&path).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn raw_frames_replay_with_their_timestamps_and_a_missing_stamp_is_an_error() {
    let dir = tmp("raw");
    let (frames, stamps) = (dir.join("f.rgb"), dir.join("f.txt"));
    let (w, h) = (4usize, 2usize);
    let data: Vec<u8> = (0..2 * w * h * 3).map(|i| i as u8).collect();
    std::fs::write(&frames, &data).unwrap();
    std::fs::write(&stamps, "1000\n2000\n").unwrap();
    let mut src = RawReplay::open(&frames, w, h, &stamps).unwrap();
    let mut f = VideoFrame::default();
    assert!(src.next_frame(&mut f).unwrap());
    assert_eq!((f.stamp_ns, &f.rgb[..], f.seq), (1000, &data[..24], 0));
    assert!(src.next_frame(&mut f).unwrap());
    assert_eq!((f.stamp_ns, &f.rgb[..]), (2000, &data[24..]));
    assert!(!src.next_frame(&mut f).unwrap());

    std::fs::write(&stamps, "1000\n").unwrap();
    let mut src = RawReplay::open(&frames, w, h, &stamps).unwrap();
    src.next_frame(&mut f).unwrap();
    let e = src.next_frame(&mut f).unwrap_err().to_string();
    assert!(e.contains("frame 1 has no timestamp"), "{e}");
    std::fs::write(&stamps, "1000\nsoon\n").unwrap();
    let e = RawReplay::open(&frames, w, h, &stamps)
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
