//! [`SequenceTracker`]: loss and reordering detection from per-publisher sequence numbers,
//! without allocation (a fixed table of publishers).

use shared_types::topics::MAX_PUBLISHERS;

/// Verdict on one received sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceCheck {
    /// Newer than everything seen from this publisher; `missed` numbers were skipped.
    InOrder {
        /// Messages skipped since the previous one.
        missed: u64,
    },
    /// Not newer than a message already seen from this publisher.
    Reordered,
}

/// The next expected sequence number of each recently seen publisher.
///
/// What a publisher sent before its first message reached this subscriber is not counted (a
/// late joiner needs no history; the logger counts it from each publisher's send ledger).
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceTracker {
    // (publisher id, next expected seq, last use); a publisher that restarts gets a new id.
    slots: [(u128, u64, u64); MAX_PUBLISHERS],
    used: usize,
    clock: u64,
}

impl SequenceTracker {
    /// Records `seq` from `publisher` and says whether it was in order.
    pub fn check(&mut self, publisher: u128, seq: u64) -> SequenceCheck {
        self.clock += 1;
        let clock = self.clock;
        if let Some(slot) = self.slots[..self.used]
            .iter_mut()
            .find(|s| s.0 == publisher)
        {
            slot.2 = clock;
            if seq < slot.1 {
                return SequenceCheck::Reordered;
            }
            let missed = seq - slot.1;
            slot.1 = seq + 1;
            return SequenceCheck::InOrder { missed };
        }
        // A publisher heard for the first time: nothing before it counts.
        let slot = if self.used < MAX_PUBLISHERS {
            self.used += 1;
            self.used - 1
        } else {
            // Replace the least recently heard publisher (most likely dead).
            let mut oldest = 0;
            for (i, s) in self.slots.iter().enumerate() {
                if s.2 < self.slots[oldest].2 {
                    oldest = i;
                }
            }
            oldest
        };
        self.slots[slot] = (publisher, seq + 1, clock);
        SequenceCheck::InOrder { missed: 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_count_as_missed_and_old_numbers_as_reordered() {
        let mut t = SequenceTracker::default();
        assert_eq!(t.check(1, 5), SequenceCheck::InOrder { missed: 0 });
        assert_eq!(t.check(1, 6), SequenceCheck::InOrder { missed: 0 });
        assert_eq!(t.check(1, 9), SequenceCheck::InOrder { missed: 2 });
        assert_eq!(t.check(1, 8), SequenceCheck::Reordered);
        assert_eq!(t.check(1, 9), SequenceCheck::Reordered);
        // Another publisher has its own numbering.
        assert_eq!(t.check(2, 0), SequenceCheck::InOrder { missed: 0 });
        assert_eq!(t.check(1, 10), SequenceCheck::InOrder { missed: 0 });
    }

    #[test]
    fn a_full_table_forgets_the_least_recently_heard_publisher() {
        let mut t = SequenceTracker::default();
        for p in 0..MAX_PUBLISHERS as u128 {
            t.check(p, 0);
        }
        t.check(0, 1); // publisher 0 heard again; 1 is now the stalest
        t.check(100, 0);
        // 0 is remembered (a repeat is reordering), 1 was forgotten (a repeat looks new).
        assert_eq!(t.check(0, 1), SequenceCheck::Reordered);
        assert_eq!(t.check(1, 0), SequenceCheck::InOrder { missed: 0 });
    }
}
