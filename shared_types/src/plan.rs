//! What the planner publishes besides the command: [`PlanDiagnostics`] and [`Waypoints`].

use crate::message::Header;
use crate::PayloadObservation;
use iceoryx2::prelude::ZeroCopySend;

/// Longest planning horizon carried on the wire; paths hold horizon + 1 points.
pub const MAX_HORIZON: usize = 15;
/// Points in a predicted path or a waypoint list (current + `MAX_HORIZON`).
pub const MAX_PATH_POINTS: usize = MAX_HORIZON + 1;

wire_struct! {
    /// How the planner reached this tick's command: cost, time, iterations, the inference
    /// kernel and the predicted payload path (mean over particles) of the chosen action
    /// sequence.
    #[type_name("latent_flight::PlanDiagnostics::v2")]
    pub message struct PlanDiagnostics {
        /// Common header; `step` is the tick planned for.
        pub header: Header [""],
        /// Predicted cost of the chosen action sequence.
        pub predicted_cost: f32 [""],
        /// Wall time spent planning.
        pub plan_time_ms: f32 ["ms"],
        /// Optimiser iterations completed.
        pub iterations: u32 [""],
        /// Points used in the predicted path arrays.
        pub path_len: u8 [""],
        /// 1 when the time budget ran out and the best answer so far was sent.
        pub budget_exhausted: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 2] [""],
        /// The inference kernel the rollouts ran on (`avx512-bf16`, `avx512`, `avx2`,
        /// `portable`; empty without a model): kernels round differently, so a replay
        /// reproduces a flight bit for bit only on the kernel it flew.
        pub kernel: crate::Text32 [""],
        /// Predicted payload u over the horizon (index 0 = now).
        pub path_u_px: [f32; 16] ["px"],
        /// Predicted payload v over the horizon.
        pub path_v_px: [f32; 16] ["px"],
        /// Predicted blob area over the horizon.
        pub path_area_px: [f32; 16] ["px^2"],
    }
}

wire_struct! {
    /// The path-following targets for this tick: the current waypoint and the next ones.
    #[type_name("latent_flight::Waypoints::v1")]
    pub message struct Waypoints {
        /// Common header.
        pub header: Header [""],
        /// Index of the current waypoint in the path.
        pub index: u32 [""],
        /// Waypoints in the whole path.
        pub path_points: u32 [""],
        /// Target u, current first.
        pub u_px: [f32; 16] ["px"],
        /// Target v, current first.
        pub v_px: [f32; 16] ["px"],
        /// Target blob area, current first.
        pub area_px: [f32; 16] ["px^2"],
        /// Targets used in the arrays.
        pub count: u8 [""],
        /// 1 once the first waypoint has been reached (tracking error counts from then).
        pub started: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 6] [""],
    }
}

impl Waypoints {
    /// Pixel distance of `obs` from the current target: the one definition of the tracking
    /// error (analyze's figures, the log's plot channel). `None` unless the payload is
    /// tracked, the path has started and a target is set.
    pub fn tracking_error_px(&self, obs: &PayloadObservation) -> Option<f64> {
        (obs.is_tracked() && self.started == 1 && self.count > 0)
            .then(|| f64::from(obs.u_px - self.u_px[0]).hypot(f64::from(obs.v_px - self.v_px[0])))
    }
}
