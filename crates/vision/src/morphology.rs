//! [`erode_3x3`] and [`open_3x3`]: erosion (then dilation) with a 3×3 square, removing
//! specks and thin lines (sensor noise, grout). The tracker opens by reconstruction: a
//! component of the mask survives if its erosion is not empty, and keeps its exact shape —
//! a plain open would shave the rim of a small disc and bias its area low.

/// Opens the 0/1 `mask` (`width × height`) in place; `scratch` is reused between calls.
/// Pixels outside the image count as background, so a blob touching the border loses its
/// outermost row there, as with OpenCV's default border for erosion.
pub fn open_3x3(mask: &mut [u8], width: usize, height: usize, scratch: &mut Vec<u8>) {
    scratch.clear();
    scratch.resize(mask.len(), 0);
    // Separable: a 3×3 minimum is a horizontal then a vertical minimum (likewise maximum).
    filter(mask, scratch, width, height, u8::min, 0);
    filter(scratch, mask, width, height, u8::max, 0);
}

/// Writes the 3×3 erosion of the 0/1 `mask` into `out` (pixels outside count as background);
/// `scratch` is reused between calls.
pub fn erode_3x3(
    mask: &[u8],
    width: usize,
    height: usize,
    out: &mut Vec<u8>,
    scratch: &mut Vec<u8>,
) {
    out.clear();
    out.extend_from_slice(mask);
    scratch.clear();
    scratch.resize(mask.len(), 0);
    filter(out, scratch, width, height, u8::min, 0);
    std::mem::swap(out, scratch);
}

/// `dst` = 3×3 `op` (min or max) of `src`, with `edge` outside the image; `src` is used as
/// the second buffer of the separable pass and overwritten.
fn filter(
    src: &mut [u8],
    dst: &mut [u8],
    width: usize,
    height: usize,
    op: fn(u8, u8) -> u8,
    edge: u8,
) {
    // Horizontal pass: src → dst.
    for y in 0..height {
        let row = &src[y * width..(y + 1) * width];
        let out = &mut dst[y * width..(y + 1) * width];
        for x in 0..width {
            let l = if x > 0 { row[x - 1] } else { edge };
            let r = if x + 1 < width { row[x + 1] } else { edge };
            out[x] = op(op(l, row[x]), r);
        }
    }
    // Vertical pass: dst → src, then copy back to dst.
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let up = if y > 0 { dst[i - width] } else { edge };
            let down = if y + 1 < height { dst[i + width] } else { edge };
            src[i] = op(op(up, dst[i]), down);
        }
    }
    dst.copy_from_slice(src);
}
