//! [`Checklist`]: the verdict on each item a flight needs, printed as a list; passed only
//! when no item failed.

use std::fmt;

/// One item's verdict.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// It is ready; what was seen.
    Pass(String),
    /// It is not; why, and what to do.
    Fail(String),
    /// The mission does not need it (no model for an explorer, say); why.
    NotNeeded(String),
}

/// An item and its verdict.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Check {
    /// What was checked ("drone answers `command`").
    pub item: &'static str,
    /// The verdict.
    pub verdict: Verdict,
}

impl Check {
    /// A passed item.
    pub fn pass(item: &'static str, seen: impl Into<String>) -> Self {
        Self {
            item,
            verdict: Verdict::Pass(seen.into()),
        }
    }

    /// A failed item.
    pub fn fail(item: &'static str, why: impl Into<String>) -> Self {
        Self {
            item,
            verdict: Verdict::Fail(why.into()),
        }
    }

    /// An item the mission does not need.
    pub fn not_needed(item: &'static str, why: impl Into<String>) -> Self {
        Self {
            item,
            verdict: Verdict::NotNeeded(why.into()),
        }
    }

    /// Whether it failed.
    pub fn failed(&self) -> bool {
        matches!(self.verdict, Verdict::Fail(_))
    }
}

/// Every item's verdict, in the order checked.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Checklist {
    /// The items.
    pub checks: Vec<Check>,
}

impl Checklist {
    /// Adds items.
    pub fn extend(&mut self, checks: impl IntoIterator<Item = Check>) {
        self.checks.extend(checks);
    }

    /// Whether every needed item passed.
    pub fn passed(&self) -> bool {
        !self.checks.iter().any(Check::failed)
    }

    /// The failed items.
    pub fn failures(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.failed())
    }
}

impl fmt::Display for Checklist {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let width = self.checks.iter().map(|c| c.item.len()).max().unwrap_or(0);
        for c in &self.checks {
            let (mark, text) = match &c.verdict {
                Verdict::Pass(t) => ("PASS", t),
                Verdict::Fail(t) => ("FAIL", t),
                Verdict::NotNeeded(t) => ("n/a ", t),
            };
            writeln!(f, "[{mark}] {:<width$}  {text}", c.item)?;
        }
        let failed = self.failures().count();
        if failed == 0 {
            writeln!(f, "preflight: ready to fly")
        } else {
            writeln!(f, "preflight: NOT ready, {failed} item(s) failed")
        }
    }
}
