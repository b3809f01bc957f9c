//! [`TrackingCost`]: the method's cost of a predicted observation sequence against the goals,
//! Σ_t mean_dims |ô_t − g_t| / σ_obs, plus optional terms: action magnitude and smoothness,
//! a keep-out region in the image (an obstacle) and an out-of-frame penalty.

use crate::planning::point::Point;

/// A rectangle of the image the payload must stay out of (normalised u, v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOut {
    /// Left edge.
    pub u_min: f32,
    /// Right edge.
    pub u_max: f32,
    /// Top edge.
    pub v_min: f32,
    /// Bottom edge.
    pub v_max: f32,
}

/// Cost settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingCost {
    /// Scale of each observation dimension (the data's standard deviation).
    pub obs_sigma: [f32; 3],
    /// Weight of Σ |a|².
    pub action_weight: f32,
    /// Weight of Σ |a_t − a_{t−1}|².
    pub smoothness_weight: f32,
    /// Obstacle, if any.
    pub keep_out: Option<KeepOut>,
    /// Cost per step spent inside the keep-out region.
    pub keep_out_penalty: f32,
    /// Cost per step predicted outside the image.
    pub out_of_frame_penalty: f32,
}

impl Default for TrackingCost {
    fn default() -> Self {
        Self {
            obs_sigma: [0.1, 0.1, 2e-4],
            action_weight: 0.0,
            smoothness_weight: 0.0,
            keep_out: None,
            keep_out_penalty: 10.0,
            out_of_frame_penalty: 10.0,
        }
    }
}

impl TrackingCost {
    /// Cost of one step's predicted observation against its goal.
    #[inline]
    pub fn step(&self, predicted: &Point, goal: &Point) -> f32 {
        let mut c = (0..3)
            .map(|j| (predicted[j] - goal[j]).abs() / self.obs_sigma[j])
            .sum::<f32>()
            / 3.0;
        let (u, v) = (predicted[0], predicted[1]);
        if !(0.0..=1.0).contains(&u) || !(0.0..=1.0).contains(&v) {
            c += self.out_of_frame_penalty;
        }
        if let Some(k) = &self.keep_out {
            if (k.u_min..=k.u_max).contains(&u) && (k.v_min..=k.v_max).contains(&v) {
                c += self.keep_out_penalty;
            }
        }
        c
    }

    /// The action terms of a sequence (`horizon × action_dim`), after `previous` (the action
    /// being executed now).
    pub fn actions(&self, sequence: &[f32], previous: &[f32]) -> f32 {
        if self.action_weight == 0.0 && self.smoothness_weight == 0.0 {
            return 0.0;
        }
        let a = previous.len().max(1);
        let mut c = 0.0;
        let mut prev = previous;
        for step in sequence.chunks_exact(a) {
            c += self.action_weight * step.iter().map(|x| x * x).sum::<f32>();
            c += self.smoothness_weight
                * step
                    .iter()
                    .zip(prev)
                    .map(|(x, p)| (x - p).powi(2))
                    .sum::<f32>();
            prev = step;
        }
        c
    }
}
