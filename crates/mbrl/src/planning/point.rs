//! [`Point`]: a normalised observation or target, (u/640, v/480, area/(640·480)), what the
//! paths, the costs and the controllers all speak.

/// A normalised observation or target: (u, v, area).
pub type Point = [f32; 3];
