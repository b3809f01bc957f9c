//! [`Discovery`]: when the tunnel looks for services appearing and going. A look lists every
//! service of this host (files in shared memory, each read) and holds up the samples waiting
//! behind it, 15 ms on average and past 100 ms at worst on a loaded machine; so it runs when
//! something changed (the other side's offers moved, a crossing topic appeared here, the
//! other side arrived), once more a moment later (a service's first port can come after the
//! service), and otherwise only seldom, in case a change went unseen.

/// The schedule, and what the looks cost.
#[derive(Debug, Clone)]
pub struct Discovery {
    recheck_ns: u64,
    full_ns: u64,
    now_due: bool,
    recheck_at_ns: Option<u64>,
    next_full_ns: u64,
    /// Looks so far.
    pub runs: u64,
    /// The longest look, ns.
    pub max_ns: u64,
    /// All looks, ns.
    pub total_ns: u64,
}

impl Discovery {
    /// A look at once; after a change, again `recheck_ns` later; without one, every
    /// `full_ns`.
    pub fn new(now_ns: u64, recheck_ns: u64, full_ns: u64) -> Self {
        Self {
            recheck_ns,
            full_ns,
            now_due: true,
            recheck_at_ns: None,
            next_full_ns: now_ns,
            runs: 0,
            max_ns: 0,
            total_ns: 0,
        }
    }

    /// Something changed at `now_ns`: look now, and again a moment later.
    pub fn changed(&mut self, now_ns: u64) {
        self.now_due = true;
        self.recheck_at_ns = Some(now_ns + self.recheck_ns);
    }

    /// Whether a look is due at `now_ns`.
    pub fn due(&self, now_ns: u64) -> bool {
        self.now_due
            || now_ns >= self.next_full_ns
            || self.recheck_at_ns.is_some_and(|t| now_ns >= t)
    }

    /// A look started at `now_ns` took `took_ns`.
    pub fn ran(&mut self, now_ns: u64, took_ns: u64) {
        self.runs += 1;
        self.max_ns = self.max_ns.max(took_ns);
        self.total_ns += took_ns;
        self.now_due = false;
        if self.recheck_at_ns.is_some_and(|t| now_ns >= t) {
            self.recheck_at_ns = None;
        }
        self.next_full_ns = now_ns + took_ns + self.full_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_look_at_the_start_after_each_change_and_a_moment_later_and_seldom_else() {
        let mut d = Discovery::new(0, 1_000 * MS, 30_000 * MS);
        assert!(d.due(0));
        d.ran(0, MS);
        // Nothing changed: none until the full period.
        assert!(!d.due(100 * MS) && !d.due(29_000 * MS) && d.due(30_001 * MS));
        d.ran(30_001 * MS, MS);
        d.changed(31_000 * MS);
        assert!(d.due(31_000 * MS));
        d.ran(31_000 * MS, 2 * MS);
        assert!(!d.due(31_500 * MS) && d.due(32_000 * MS));
        d.ran(32_000 * MS, MS);
        assert!(!d.due(33_000 * MS) && !d.due(61_000 * MS) && d.due(62_001 * MS));
        assert_eq!((d.runs, d.max_ns), (4, 2 * MS));
    }

    #[test]
    fn a_change_during_the_wait_for_the_recheck_keeps_it() {
        let mut d = Discovery::new(0, 1_000 * MS, 30_000 * MS);
        d.ran(0, 0);
        d.changed(100 * MS);
        d.ran(100 * MS, 0);
        d.changed(600 * MS);
        d.ran(600 * MS, 0);
        assert!(!d.due(1_500 * MS) && d.due(1_600 * MS));
    }
}
