//! [`Guard`]: the explorer's safety bounds. Exploration only while the payload is in sight;
//! once it is lost, steer back towards the image centre from where it was last seen, then
//! hover, then (in real time) stop commanding so the drone side hovers and lands; and keep
//! the drone's height within bounds whatever the command.

use runtime::BlindWatch;
use shared_types::{IMAGE_HEIGHT_PX, IMAGE_WIDTH_PX};

use crate::config::ExplorerConfig;

/// What the explorer does on a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// The payload is in sight: the random explorer's command.
    Explore,
    /// Lost for less than `recover_s`: this command, towards the centre from where the
    /// payload was last seen.
    Recover([f64; 3]),
    /// Lost for longer (or never seen): hover.
    Hover,
    /// Out of sight past `blind_land_after_s`: no command at all.
    Silent,
}

/// The bounds, and what they remember: where and when the payload was last seen.
#[derive(Debug, Clone)]
pub struct Guard {
    max_command: f64,
    recover_ns: u64,
    /// The area in the middle of the explorer's depth range (px, geometric mean).
    area_mid_px: f64,
    height_m: (f64, f64),
    blind: BlindWatch,
    /// (u px, v px, area px) when last seen, and when.
    last_seen: Option<((f64, f64, f64), u64)>,
}

impl Guard {
    /// The bounds of `cfg`; `realtime` (only there does a blind explorer go silent: a
    /// lockstep world waits for every tick's command).
    pub fn new(cfg: &ExplorerConfig, realtime: bool) -> Self {
        let (lo, hi) = cfg.params().area_range_px;
        Self {
            max_command: cfg.max_command,
            recover_ns: (cfg.recover_s * 1e9) as u64,
            area_mid_px: (lo * hi).sqrt(),
            height_m: (cfg.min_height_m, cfg.max_height_m),
            blind: BlindWatch::new(if realtime {
                cfg.blind_land_after_s
            } else {
                0.0
            }),
            last_seen: None,
        }
    }

    /// The decision at `now_ns`; `seen`: the payload's (u, v, area) in a fresh, tracked
    /// observation, if there is one.
    pub fn decide(&mut self, now_ns: u64, seen: Option<(f64, f64, f64)>) -> Decision {
        if !self.blind.update(now_ns, seen.is_some()) {
            return Decision::Silent;
        }
        if let Some(p) = seen {
            self.last_seen = Some((p, now_ns));
            return Decision::Explore;
        }
        match self.last_seen {
            Some((p, at)) if now_ns.saturating_sub(at) <= self.recover_ns => {
                Decision::Recover(self.towards_centre(p))
            }
            _ => Decision::Hover,
        }
    }

    /// Whether it has gone silent.
    pub fn given_up(&self) -> bool {
        self.blind.given_up()
    }

    /// A command that moves the payload from `(u, v, area)` towards the image centre and the
    /// middle of the depth range, proportional to the offset (full command at a quarter of
    /// the image away). The axes as the random explorer's steering: vx moves u, vz moves v
    /// (up towards v = 0), vy away from the camera shrinks the area.
    fn towards_centre(&self, (u, v, area): (f64, f64, f64)) -> [f64; 3] {
        let (w, h) = (f64::from(IMAGE_WIDTH_PX), f64::from(IMAGE_HEIGHT_PX));
        let m = self.max_command;
        let push = |offset: f64| (2.0 * offset).clamp(-1.0, 1.0) * m;
        [
            push((w / 2.0 - u) / (w / 2.0)),
            push((area.max(1.0) / self.area_mid_px).ln() / 2.0),
            push((v - h / 2.0) / (h / 2.0)),
        ]
    }

    /// `command` within the height bounds at the drone's height `height_m` (unknown: as it
    /// is): above the upper bound it descends at half the largest command, below the lower
    /// one it does not descend.
    pub fn bound_height(&self, mut command: [f64; 3], height_m: Option<f64>) -> [f64; 3] {
        let (lo, hi) = self.height_m;
        match height_m {
            Some(h) if h > hi => command[2] = command[2].min(-self.max_command / 2.0),
            Some(h) if h < lo => command[2] = command[2].max(0.0),
            _ => {}
        }
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn cfg() -> ExplorerConfig {
        let mission = runtime::config::MissionFile::parse(
            "m.toml".into(),
            "[explorer]\nrecover_s = 1.0\nblind_land_after_s = 5.0\n".into(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        ExplorerConfig::from_mission(&mission).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn lost_payload_recovers_towards_the_centre_then_hovers_then_goes_silent() {
        let mut g = Guard::new(&cfg(), true);
        assert_eq!(g.decide(0, None), Decision::Hover, "never seen: hover");
        // Seen near the left edge, high in the image, too close.
        assert_eq!(g.decide(S, Some((40.0, 60.0, 900.0))), Decision::Explore);
        let Decision::Recover(c) = g.decide(S + S / 2, None) else {
            panic!("recovers within recover_s");
        };
        assert!(c[0] > 0.0, "right, to bring u up to the centre: {c:?}");
        assert!(c[2] < 0.0, "down, to bring v down to the centre: {c:?}");
        assert!(c[1] > 0.0, "away, to shrink the area: {c:?}");
        assert!(
            c.iter().all(|x| x.abs() <= 0.5),
            "within max_command: {c:?}"
        );
        assert_eq!(g.decide(2 * S + 1, None), Decision::Hover);
        assert_eq!(g.decide(6 * S, None), Decision::Hover, "5 s is not past it");
        assert_eq!(g.decide(6 * S + 1, None), Decision::Silent);
        assert!(g.given_up());
        assert_eq!(
            g.decide(7 * S, Some((320.0, 240.0, 300.0))),
            Decision::Explore
        );
        assert!(!g.given_up());
    }

    #[test]
    fn lockstep_never_goes_silent_and_height_bounds_hold() {
        let mut g = Guard::new(&cfg(), false);
        assert_eq!(g.decide(0, None), Decision::Hover);
        assert_eq!(g.decide(1_000 * S, None), Decision::Hover);
        let c = [0.1, 0.2, 0.4];
        assert_eq!(g.bound_height(c, Some(2.5))[2], -0.25, "too high: down");
        assert_eq!(g.bound_height([0.1, 0.2, -0.4], Some(0.3))[2], 0.0);
        assert_eq!(
            g.bound_height(c, Some(0.3)),
            c,
            "climbing from too low is fine"
        );
        assert_eq!(g.bound_height(c, None), c);
        assert_eq!(g.bound_height(c, Some(1.0)), c);
    }
}
