//! [`PeerWatch`]: whether the other side is there, from when it was last heard (every clock
//! exchange hears it), so that the tunnel says when it waits, finds or loses it.

/// What the tunnel knows of the other side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// Never heard yet.
    Waiting,
    /// Heard within the silence bound.
    Present,
    /// Heard before, silent past the bound.
    Gone,
}

/// A change worth saying.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerChange {
    /// First heard, or heard again after it was gone.
    Arrived,
    /// Silent past the bound.
    Left,
    /// Still never heard, `waited_ns` after the start (said once).
    Missing {
        /// Since the start.
        waited_ns: u64,
    },
}

/// The other side's presence.
#[derive(Debug, Clone)]
pub struct PeerWatch {
    silent_ns: u64,
    missing_after_ns: u64,
    started_ns: u64,
    last_heard_ns: Option<u64>,
    state: Peer,
    said_missing: bool,
}

impl PeerWatch {
    /// Starting at `now_ns`: gone after `silent_ns` without a word, reported missing once
    /// if not heard within `missing_after_ns`.
    pub fn new(now_ns: u64, silent_ns: u64, missing_after_ns: u64) -> Self {
        Self {
            silent_ns,
            missing_after_ns,
            started_ns: now_ns,
            last_heard_ns: None,
            state: Peer::Waiting,
            said_missing: false,
        }
    }

    /// The other side was heard at `now_ns`.
    pub fn heard(&mut self, now_ns: u64) -> Option<PeerChange> {
        self.last_heard_ns = Some(now_ns);
        let was = std::mem::replace(&mut self.state, Peer::Present);
        (was != Peer::Present).then_some(PeerChange::Arrived)
    }

    /// Time passed to `now_ns`.
    pub fn poll(&mut self, now_ns: u64) -> Option<PeerChange> {
        match (self.state, self.last_heard_ns) {
            (Peer::Present, Some(t)) if now_ns.saturating_sub(t) > self.silent_ns => {
                self.state = Peer::Gone;
                Some(PeerChange::Left)
            }
            (Peer::Waiting, _) if !self.said_missing => {
                let waited_ns = now_ns.saturating_sub(self.started_ns);
                (waited_ns >= self.missing_after_ns).then(|| {
                    self.said_missing = true;
                    PeerChange::Missing { waited_ns }
                })
            }
            _ => None,
        }
    }

    /// What is known now.
    pub fn state(&self) -> Peer {
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn waiting_then_present_then_gone_then_back() {
        let mut w = PeerWatch::new(0, S, 5 * S);
        assert_eq!(w.poll(S), None);
        assert_eq!(
            w.poll(5 * S),
            Some(PeerChange::Missing { waited_ns: 5 * S })
        );
        assert_eq!(w.poll(6 * S), None, "said once");
        assert_eq!(w.heard(7 * S), Some(PeerChange::Arrived));
        assert_eq!(w.heard(7 * S + S / 2), None);
        assert_eq!(w.poll(8 * S), None);
        assert_eq!(w.poll(8 * S + S / 2 + 1), Some(PeerChange::Left));
        assert_eq!(w.state(), Peer::Gone);
        assert_eq!(w.poll(20 * S), None);
        assert_eq!(w.heard(21 * S), Some(PeerChange::Arrived));
        assert_eq!(w.state(), Peer::Present);
    }
}
