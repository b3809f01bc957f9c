//! [`BlindWatch`]: in real time, how long a commanding node (the planner, the explorer) has
//! not seen the payload, and whether it has given up commanding (so the drone side hovers
//! and then lands, rather than hover blind until the battery is flat).

/// Since when the payload has been out of sight, against a limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlindWatch {
    /// Out of sight this long (ns) gives up; 0: never.
    limit_ns: u64,
    /// Since when it has not been seen (`None`: before the first tick).
    since_ns: Option<u64>,
    given_up: bool,
}

impl BlindWatch {
    /// Gives up after `limit_s` seconds out of sight (0: never).
    pub fn new(limit_s: f64) -> Self {
        Self {
            limit_ns: (limit_s * 1e9) as u64,
            since_ns: None,
            given_up: false,
        }
    }

    /// The tick at `now_ns` saw the payload (`seen`) or not; whether to command.
    pub fn update(&mut self, now_ns: u64, seen: bool) -> bool {
        // The flight starts unseen: the clock runs from the first tick.
        let since = *self.since_ns.get_or_insert(now_ns);
        if seen {
            self.since_ns = Some(now_ns);
            if self.given_up {
                self.given_up = false;
                tracing::warn!("the payload is in sight again: commanding");
            }
        } else if self.limit_ns > 0
            && now_ns.saturating_sub(since) > self.limit_ns
            && !self.given_up
        {
            self.given_up = true;
            tracing::warn!(
                "payload out of sight for {} s: no more commands, so the drone hovers and lands",
                self.limit_ns as f64 * 1e-9
            );
        }
        !self.given_up
    }

    /// Whether it has given up.
    pub fn given_up(&self) -> bool {
        self.given_up
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn out_of_sight_past_the_limit_gives_up_and_sight_resumes_commanding() {
        let mut w = BlindWatch::new(5.0);
        assert!(w.update(100 * S, false), "the first tick starts the clock");
        assert!(w.update(105 * S, false), "exactly the limit is not past it");
        assert!(!w.update(105 * S + 1, false));
        assert!(w.given_up());
        assert!(w.update(110 * S, true));
        assert!(!w.given_up());
        // Seen again resets the clock.
        assert!(w.update(114 * S, false));
        assert!(!w.update(116 * S, false));
    }

    #[test]
    fn a_zero_limit_never_gives_up() {
        let mut w = BlindWatch::new(0.0);
        assert!(w.update(0, false));
        assert!(w.update(1_000 * S, false));
    }
}
