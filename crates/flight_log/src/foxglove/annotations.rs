//! `foxglove.ImageAnnotations`: circles, points and lines, and labels drawn over an image
//! in its pixels (origin: the top-left corner of the top-left pixel).

use shared_types::{write_json_string, WireField};

use super::time_json;

/// A colour, each channel 0–1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Color {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

impl Color {
    /// Nothing drawn.
    pub const NONE: Color = Color::rgba(0.0, 0.0, 0.0, 0.0);

    /// A colour from its channels.
    pub const fn rgba(r: f32, g: f32, b: f32, a: f32) -> Self {
        Self { r, g, b, a }
    }

    fn write_json(self, out: &mut String) {
        out.push_str("{\"r\":");
        self.r.write_json(out);
        out.push_str(",\"g\":");
        self.g.write_json(out);
        out.push_str(",\"b\":");
        self.b.write_json(out);
        out.push_str(",\"a\":");
        self.a.write_json(out);
        out.push('}');
    }
}

/// A circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre.
    pub center_px: (f32, f32),
    /// Diameter.
    pub diameter_px: f32,
    /// Line thickness.
    pub thickness_px: f32,
    /// Inside.
    pub fill: Color,
    /// Outline.
    pub outline: Color,
}

/// How a [`PointsAnnotation`]'s points are drawn (`foxglove.PointsAnnotationType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PointsKind {
    /// Each point alone.
    Points = 1,
    /// A closed polygon.
    LineLoop = 2,
    /// Connected segments.
    LineStrip = 3,
    /// Separate segments, two points each.
    LineList = 4,
}

/// Points or a line.
#[derive(Debug, Clone, PartialEq)]
pub struct PointsAnnotation {
    /// How they are drawn.
    pub kind: PointsKind,
    /// The points.
    pub points_px: Vec<(f32, f32)>,
    /// Stroke (and point) colour.
    pub color: Color,
    /// Fill of a closed polygon.
    pub fill: Color,
    /// Stroke thickness (point size for `Points`).
    pub thickness_px: f32,
}

/// A text label.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// Bottom-left corner of the text.
    pub position_px: (f32, f32),
    /// The text.
    pub text: String,
    /// Font size.
    pub font_size_px: f32,
    /// Text colour.
    pub color: Color,
    /// Background.
    pub background: Color,
}

/// What is drawn over one image.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImageAnnotations {
    /// Circles.
    pub circles: Vec<Circle>,
    /// Points and lines.
    pub points: Vec<PointsAnnotation>,
    /// Labels.
    pub labels: Vec<Label>,
}

fn point_json((x, y): (f32, f32), out: &mut String) {
    super::point2_json(x, y, out);
}

fn list<T>(items: &[T], out: &mut String, mut item: impl FnMut(&T, &mut String)) {
    out.push('[');
    for (i, t) in items.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        item(t, out);
    }
    out.push(']');
}

impl ImageAnnotations {
    /// Removes everything.
    pub fn clear(&mut self) {
        self.circles.clear();
        self.points.clear();
        self.labels.clear();
    }

    /// Appends the `foxglove.ImageAnnotations` message for the image stamped `stamp_ns`:
    /// the message and each annotation carry that timestamp, so Foxglove draws them on that
    /// image (its Image panel's "sync annotations" matches them exactly).
    pub fn write_json(&self, stamp_ns: u64, out: &mut String) {
        let mut stamp = String::with_capacity(40);
        time_json(stamp_ns, &mut stamp);
        out.push_str("{\"timestamp\":");
        out.push_str(&stamp);
        out.push_str(",\"circles\":");
        list(&self.circles, out, |c, out| {
            out.push_str("{\"timestamp\":");
            out.push_str(&stamp);
            out.push_str(",\"position\":");
            point_json(c.center_px, out);
            out.push_str(",\"diameter\":");
            c.diameter_px.write_json(out);
            out.push_str(",\"thickness\":");
            c.thickness_px.write_json(out);
            out.push_str(",\"fill_color\":");
            c.fill.write_json(out);
            out.push_str(",\"outline_color\":");
            c.outline.write_json(out);
            out.push('}');
        });
        out.push_str(",\"points\":");
        list(&self.points, out, |p, out| {
            out.push_str("{\"timestamp\":");
            out.push_str(&stamp);
            out.push_str(",\"type\":");
            (p.kind as u8).write_json(out);
            out.push_str(",\"points\":");
            list(&p.points_px, out, |&q, out| point_json(q, out));
            out.push_str(",\"outline_color\":");
            p.color.write_json(out);
            out.push_str(",\"outline_colors\":[],\"fill_color\":");
            p.fill.write_json(out);
            out.push_str(",\"thickness\":");
            p.thickness_px.write_json(out);
            out.push('}');
        });
        out.push_str(",\"texts\":");
        list(&self.labels, out, |l, out| {
            out.push_str("{\"timestamp\":");
            out.push_str(&stamp);
            out.push_str(",\"position\":");
            point_json(l.position_px, out);
            out.push_str(",\"text\":");
            write_json_string(&l.text, out);
            out.push_str(",\"font_size\":");
            l.font_size_px.write_json(out);
            out.push_str(",\"text_color\":");
            l.color.write_json(out);
            out.push_str(",\"background_color\":");
            l.background.write_json(out);
            out.push('}');
        });
        out.push('}');
    }
}
