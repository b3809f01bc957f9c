//! [`LatentEstimate`]: the online posterior over the latent context variable z.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

/// Most latent dimensions a model may use.
pub const MAX_LATENT_DIMS: usize = 4;

wire_struct! {
    /// The current posterior q(z) = N(mean, diag sigma²) inferred from recent flight.
    #[type_name("latent_flight::LatentEstimate::v2")]
    pub message struct LatentEstimate {
        /// Common header; `step` is the tick whose transitions the estimate includes.
        pub header: Header [""],
        /// FNV-1a hash of the model file the estimate was inferred through (0: unknown): z
        /// means something only to the model it was inferred for, so a planner flying
        /// another model refuses it.
        pub model_hash: u64 [""],
        /// Posterior mean per dimension (the first `dims` are used).
        pub mean: [f32; MAX_LATENT_DIMS] [""],
        /// Posterior standard deviation per dimension.
        pub sigma: [f32; MAX_LATENT_DIMS] [""],
        /// Transitions in the inference window.
        pub window_len: u32 [""],
        /// Inference steps run this tick.
        pub inference_steps: u32 [""],
        /// Increments each time the window is flushed (task change).
        pub task_epoch: u32 [""],
        /// Latent dimensions in use (0 for a model without latent).
        pub dims: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 3] [""],
    }
}
