//! Writes one rendered frame as a binary PPM, to look at.
//!
//! `cargo run -p sim --example render_frame -- OUT.ppm [X Y Z]`

use nalgebra::Vector3;
use sim::{Camera, CameraParams, FrameRenderer, NoiseStreams, RenderParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().ok_or("usage: render_frame OUT.ppm [X Y Z]")?;
    let p: Vec<f64> = args[1..]
        .iter()
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let pos = if p.len() == 3 {
        Vector3::new(p[0], p[1], p[2])
    } else {
        Vector3::new(0.2, 0.0, 1.1)
    };
    let mut r = FrameRenderer::new(
        RenderParams::default(),
        Camera::new(CameraParams::default()),
        &NoiseStreams::new(1),
    );
    let (frame, blob) = r.render(&pos);
    let mut bytes = format!("P6\n{} {}\n255\n", frame.width_px, frame.height_px).into_bytes();
    bytes.extend_from_slice(&frame.rgb);
    std::fs::write(out, bytes)?;
    println!("wrote {out}; payload blob {blob:?}");
    Ok(())
}
