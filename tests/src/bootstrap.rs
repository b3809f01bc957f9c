//! The hierarchical bootstrap of Table 1's intervals: resample the trained models, then the
//! flights of each drawn model, so that model-to-model variance (which one trained model
//! per method cannot show) is inside the interval, not hidden by many flights of one model.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Replicates of every interval: enough for stable 2.5 % and 97.5 % percentiles.
pub const REPLICATES: usize = 2000;

/// A statistic and its 95 % percentile interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The statistic of the data as observed.
    pub value: f64,
    /// 2.5th percentile of the replicates.
    pub lo: f64,
    /// 97.5th percentile of the replicates.
    pub hi: f64,
}

impl Interval {
    /// Whether the interval excludes `x`.
    pub fn excludes(&self, x: f64) -> bool {
        !(self.lo..=self.hi).contains(&x)
    }
}

/// `stat` of `groups` (one group per model, one item per flight of it) and its interval
/// over [`REPLICATES`] resamples: models with replacement, then flights within each drawn
/// model with replacement. Seeded, so a report is reproduced exactly. `None` without data.
pub fn hierarchical<T>(
    groups: &[Vec<T>],
    seed: u64,
    stat: impl Fn(&[&T]) -> f64,
) -> Option<Interval> {
    let groups: Vec<&Vec<T>> = groups.iter().filter(|g| !g.is_empty()).collect();
    if groups.is_empty() {
        return None;
    }
    let all: Vec<&T> = groups.iter().flat_map(|g| g.iter()).collect();
    let value = stat(&all);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sample: Vec<&T> = Vec::with_capacity(all.len());
    let mut reps: Vec<f64> = (0..REPLICATES)
        .map(|_| {
            sample.clear();
            for _ in 0..groups.len() {
                let g = groups[rng.random_range(0..groups.len())];
                for _ in 0..g.len() {
                    sample.push(&g[rng.random_range(0..g.len())]);
                }
            }
            stat(&sample)
        })
        .filter(|r| !r.is_nan())
        .collect();
    if reps.is_empty() {
        return None;
    }
    reps.sort_by(f64::total_cmp);
    let at = |q: f64| reps[((q * (reps.len() - 1) as f64).round() as usize).min(reps.len() - 1)];
    Some(Interval {
        value,
        lo: at(0.025),
        hi: at(0.975),
    })
}

/// The mean of `xs`.
pub fn mean(xs: &[&f64]) -> f64 {
    xs.iter().copied().sum::<f64>() / xs.len() as f64
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_interval_holds_the_spread_between_models_not_only_between_flights() {
        // Three models 10 px apart, their flights 0.1 px apart: a flights-only interval
        // would be ±0.1; resampling models widens it to the models' spread.
        let groups: Vec<Vec<f64>> = [10.0, 20.0, 30.0]
            .iter()
            .map(|m| (0..5).map(|f| m + 0.02 * f64::from(f)).collect())
            .collect();
        let i = hierarchical(&groups, 1, mean).unwrap();
        assert!((i.value - 20.04).abs() < 1e-9, "{i:?}");
        assert!(i.lo < 15.0 && i.hi > 25.0, "{i:?}");
        assert!(i.lo >= 10.0 && i.hi <= 30.1, "{i:?}");
        // One model: only its flights' spread.
        let one = hierarchical(&groups[..1], 1, mean).unwrap();
        assert!(one.hi - one.lo < 0.1, "{one:?}");
        assert_eq!(hierarchical(&groups, 1, mean), Some(i), "seeded");
        assert!(hierarchical::<f64>(&[], 1, mean).is_none());
    }

    #[test]
    fn a_paired_difference_that_is_always_negative_excludes_zero() {
        let pairs: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|m| {
                (0..5)
                    .map(|f| {
                        let base = 10.0 + f64::from(m) * 5.0 + f64::from(f);
                        (base - 1.0, base)
                    })
                    .collect()
            })
            .collect();
        let d = hierarchical(&pairs, 2, |p| {
            p.iter().map(|(a, b)| a - b).sum::<f64>() / p.len() as f64
        })
        .unwrap();
        assert!(d.excludes(0.0), "{d:?}");
        assert!((d.value + 1.0).abs() < 1e-9);
    }
}
