//! Small PNG figures for reports: a [`Figure`] with a title, labelled axes with tick values,
//! line and point series in data coordinates, and a legend; saved with [`Figure::save_png`].
//! Text uses the public-domain 8×8 bitmap font of `font8x8`, so no font has to be installed.
#![warn(missing_docs)]

use std::path::Path;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Colours that stay distinct in print.
pub const PALETTE: [Rgb; 6] = [
    [20, 20, 20],
    [214, 39, 40],
    [31, 119, 180],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
];

/// Writing a figure failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Creating or writing the file failed.
    #[error("figure {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("figure {path}: PNG encoding: {reason}")]
    Encode {
        /// The file.
        path: std::path::PathBuf,
        /// What the encoder said.
        reason: String,
    },
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Connected line segments.
    Line,
    /// A 3×3 dot per point.
    Points,
}

#[derive(Debug, Clone)]
struct Series {
    name: String,
    points: Vec<(f64, f64)>,
    color: Rgb,
    style: Style,
}

/// A 2-D figure.
#[derive(Debug, Clone)]
pub struct Figure {
    width: usize,
    height: usize,
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<Series>,
}

/// Pixel margins around the plot area: left, right, top, bottom.
const MARGIN: (usize, usize, usize, usize) = (80, 20, 36, 48);

impl Figure {
    /// An empty figure of `width × height` pixels.
    pub fn new(width: usize, height: usize, title: &str) -> Self {
        Self {
            width: width.max(MARGIN.0 + MARGIN.1 + 50),
            height: height.max(MARGIN.2 + MARGIN.3 + 50),
            title: title.to_owned(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
        }
    }

    /// Names the axes.
    pub fn labels(mut self, x: &str, y: &str) -> Self {
        self.x_label = x.to_owned();
        self.y_label = y.to_owned();
        self
    }

    /// Adds a series; non-finite points are skipped when drawing.
    pub fn series(mut self, name: &str, points: Vec<(f64, f64)>, color: Rgb, style: Style) -> Self {
        self.series.push(Series {
            name: name.to_owned(),
            points,
            color,
            style,
        });
        self
    }

    /// The data range over all series, padded by 5 % (a unit range if there is no data).
    fn range(&self) -> ((f64, f64), (f64, f64)) {
        let finite = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in finite {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let pad = |a: f64, b: f64| {
            if a > b {
                (0.0, 1.0)
            } else if a == b {
                (a - 0.5, b + 0.5)
            } else {
                let p = 0.05 * (b - a);
                (a - p, b + p)
            }
        };
        (pad(x0, x1), pad(y0, y1))
    }

    /// Renders to RGB8 pixels, row-major.
    pub fn render(&self) -> Vec<u8> {
        let mut c = Canvas::new(self.width, self.height);
        let ((x0, x1), (y0, y1)) = self.range();
        let (l, r, t, b) = MARGIN;
        let (pw, ph) = (self.width - l - r, self.height - t - b);
        let to_px = |x: f64, y: f64| {
            (
                l as f64 + (x - x0) / (x1 - x0) * pw as f64,
                (t + ph) as f64 - (y - y0) / (y1 - y0) * ph as f64,
            )
        };
        // Grid and ticks.
        for i in 0..=4 {
            let fx = x0 + (x1 - x0) * i as f64 / 4.0;
            let fy = y0 + (y1 - y0) * i as f64 / 4.0;
            let (px, _) = to_px(fx, y0);
            let (_, py) = to_px(x0, fy);
            c.line((px, t as f64), (px, (t + ph) as f64), [225, 225, 225]);
            c.line((l as f64, py), ((l + pw) as f64, py), [225, 225, 225]);
            let xs = tick(fx);
            c.text(
                px as i64 - (xs.len() as i64 * 8) / 2,
                (t + ph + 6) as i64,
                &xs,
                PALETTE[0],
            );
            let ys = tick(fy);
            c.text(
                l as i64 - 6 - ys.len() as i64 * 8,
                py as i64 - 4,
                &ys,
                PALETTE[0],
            );
        }
        c.rect(l, t, pw, ph, PALETTE[0]);
        for s in &self.series {
            let mut prev: Option<(f64, f64)> = None;
            for &(x, y) in &s.points {
                if !(x.is_finite() && y.is_finite()) {
                    prev = None;
                    continue;
                }
                let p = to_px(x, y);
                match s.style {
                    Style::Line => {
                        if let Some(q) = prev {
                            c.line(q, p, s.color);
                        }
                    }
                    Style::Points => c.dot(p, s.color),
                }
                prev = Some(p);
            }
        }
        // Title, axis labels, legend.
        let title_x = (self.width as i64 - self.title.len() as i64 * 8) / 2;
        c.text(title_x, 12, &self.title, PALETTE[0]);
        let xl_x = (l + pw / 2) as i64 - self.x_label.len() as i64 * 4;
        c.text(xl_x, (self.height - 18) as i64, &self.x_label, PALETTE[0]);
        c.text(4, (t - 14) as i64, &self.y_label, PALETTE[0]);
        // Unnamed series (a second part of a named one) get no legend entry.
        for (i, s) in self
            .series
            .iter()
            .filter(|s| !s.name.is_empty())
            .enumerate()
        {
            let y = (t + 8 + 12 * i) as i64;
            let x = (l + pw) as i64 - 8 * (s.name.len() as i64 + 3) - 4;
            c.fill(x as usize, y as usize + 2, 12, 4, s.color);
            c.text(x + 16, y, &s.name, s.color);
        }
        c.rgb
    }

    /// Writes the figure as a PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), PlotError> {
        let rgb = self.render();
        let file = std::fs::File::create(path).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let encode = |e: png::EncodingError| PlotError::Encode {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut enc = png::Encoder::new(
            std::io::BufWriter::new(file),
            self.width as u32,
            self.height as u32,
        );
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(encode)?;
        writer.write_image_data(&rgb).map_err(encode)?;
        writer.finish().map_err(encode)
    }
}

/// A tick label: 3 significant digits, scientific for very small or large values.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

struct Canvas {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Self {
            w,
            h,
            rgb: vec![255; w * h * 3],
        }
    }

    fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn fill(&mut self, x: usize, y: usize, w: usize, h: usize, c: Rgb) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx as i64, yy as i64, c);
            }
        }
    }

    fn rect(&mut self, x: usize, y: usize, w: usize, h: usize, c: Rgb) {
        let (x0, y0, x1, y1) = (x as f64, y as f64, (x + w) as f64, (y + h) as f64);
        self.line((x0, y0), (x1, y0), c);
        self.line((x1, y0), (x1, y1), c);
        self.line((x1, y1), (x0, y1), c);
        self.line((x0, y1), (x0, y0), c);
    }

    fn dot(&mut self, (x, y): (f64, f64), c: Rgb) {
        let (x, y) = (x.round() as i64, y.round() as i64);
        for dy in -1..=1 {
            for dx in -1..=1 {
                self.set(x + dx, y + dy, c);
            }
        }
    }

    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: Rgb) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as usize;
        // A line far outside the canvas (a wild data point) is not walked pixel by pixel.
        if steps > 4 * (self.w + self.h) {
            return;
        }
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            self.set(
                (x0 + t * (x1 - x0)).round() as i64,
                (y0 + t * (y1 - y0)).round() as i64,
                c,
            );
        }
    }

    fn text(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        for (i, ch) in s.chars().enumerate() {
            let glyph = font8x8::legacy::BASIC_LEGACY
                .get(ch as usize)
                .copied()
                .unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        self.set(x + 8 * i as i64 + col, y + row as i64, c);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick(0.0), "0.000");
        assert_eq!(tick(0.25), "0.250");
        assert_eq!(tick(12.345), "12.35");
        assert_eq!(tick(640.0), "640");
        assert_eq!(tick(1.5e-5), "1.50e-5");
    }

    #[test]
    fn series_land_where_their_data_says() {
        let f = Figure::new(300, 200, "t").series(
            "a",
            vec![(0.0, 0.0), (1.0, 1.0), (f64::NAN, 3.0)],
            PALETTE[1],
            Style::Points,
        );
        let rgb = f.render();
        let at = |x: usize, y: usize| &rgb[(y * 300 + x) * 3..(y * 300 + x) * 3 + 3];
        // (0, 0) is 5 % in from the lower left of the plot area; (1, 1) from the upper right.
        let (l, r, t, b) = MARGIN;
        let (pw, ph) = (300 - l - r, 200 - t - b);
        let x0 = l as f64 + pw as f64 * 0.05 / 1.1;
        let y0 = (t + ph) as f64 - ph as f64 * 0.05 / 1.1;
        assert_eq!(at(x0.round() as usize, y0.round() as usize), PALETTE[1]);
    }
}
