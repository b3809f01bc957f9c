//! Inference of a frozen ensemble, as fast as the CPU allows: weights packed once per
//! [`kernel::Kernel`] (chosen at run time from the CPU's features, `LF_KERNEL` to pin one),
//! micro-kernels with bias and activation fused into their stores, and a persistent
//! [`worker_pool::WorkerPool`]. Training keeps [`crate::model::ensemble_mlp`]'s GEMMs.

pub mod kernel;
pub mod packed_ensemble;
pub mod packed_layer;
pub mod portable;
pub mod tile_output;
pub mod worker_pool;

#[cfg(target_arch = "x86_64")]
pub mod avx2;
#[cfg(target_arch = "x86_64")]
pub mod avx512;
#[cfg(target_arch = "x86_64")]
pub mod avx512_bf16;
#[cfg(target_arch = "x86_64")]
pub mod avx512_ymm;
