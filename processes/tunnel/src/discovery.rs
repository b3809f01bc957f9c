//! [`Discovery`]: when the tunnel looks for services appearing and going. A look lists every
//! service of this host (files in shared memory, each read), which holds up the samples
//! waiting behind it; so it runs often only while things change (the start, the other side
//! arriving or leaving) and seldom once they have settled.

/// The schedule, and what the looks cost.
#[derive(Debug, Clone)]
pub struct Discovery {
    fast_ns: u64,
    slow_ns: u64,
    settle_ns: u64,
    fast_until_ns: u64,
    next_ns: u64,
    /// Looks so far.
    pub runs: u64,
    /// The longest look, ns.
    pub max_ns: u64,
    /// All looks, ns.
    pub total_ns: u64,
}

impl Discovery {
    /// From `now_ns`: every `fast_ns` for `settle_ns`, then every `slow_ns`.
    pub fn new(now_ns: u64, fast_ns: u64, slow_ns: u64, settle_ns: u64) -> Self {
        Self {
            fast_ns,
            slow_ns,
            settle_ns,
            fast_until_ns: now_ns + settle_ns,
            next_ns: now_ns,
            runs: 0,
            max_ns: 0,
            total_ns: 0,
        }
    }

    /// Whether a look is due at `now_ns`.
    pub fn due(&self, now_ns: u64) -> bool {
        now_ns >= self.next_ns
    }

    /// A look started at `now_ns` took `took_ns`: the next is scheduled.
    pub fn ran(&mut self, now_ns: u64, took_ns: u64) {
        self.runs += 1;
        self.max_ns = self.max_ns.max(took_ns);
        self.total_ns += took_ns;
        let period = if now_ns < self.fast_until_ns {
            self.fast_ns
        } else {
            self.slow_ns
        };
        self.next_ns = now_ns + took_ns + period;
    }

    /// Something changed (the other side came or went): look often again for a while, and
    /// now.
    pub fn hurry(&mut self, now_ns: u64) {
        self.fast_until_ns = now_ns + self.settle_ns;
        self.next_ns = now_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn often_at_the_start_and_after_a_change_seldom_once_settled() {
        let mut d = Discovery::new(0, 100 * MS, 2_000 * MS, 1_000 * MS);
        assert!(d.due(0));
        d.ran(0, MS);
        assert!(!d.due(100 * MS) && d.due(101 * MS));
        d.ran(1_500 * MS, 2 * MS);
        assert!(!d.due(3_000 * MS) && d.due(3_502 * MS));
        d.hurry(3_100 * MS);
        assert!(d.due(3_100 * MS));
        d.ran(3_100 * MS, 0);
        assert!(d.due(3_200 * MS));
        assert_eq!((d.runs, d.max_ns), (3, 2 * MS));
    }
}
