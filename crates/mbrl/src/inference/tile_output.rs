//! What a tile does once its dot products are summed: the [`Epilogue`] it applies after the
//! bias, and the [`Store`] it writes to. Every kernel takes both, one definition for all.

use crate::model::ensemble_mlp::Activation;

/// What the store of a layer applies after bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Epilogue {
    /// Nothing (the output layer).
    Linear,
    /// x · sigmoid(x).
    Silu,
    /// x · sigmoid(x) to 1e-4 (the bf16 kernel's hidden layers, whose error is bf16's 2e-3;
    /// the f32 kernels compute it as [`Epilogue::Silu`]).
    SiluBf16,
    /// max(0, x).
    Relu,
}

impl From<Activation> for Epilogue {
    fn from(a: Activation) -> Self {
        match a {
            Activation::Silu => Epilogue::Silu,
            Activation::Relu => Epilogue::Relu,
        }
    }
}

/// Where a tile writes: row-major with row stride `ld` elements.
#[derive(Debug, Clone, Copy)]
pub enum Store {
    /// f32 values.
    F32 {
        /// First element.
        ptr: *mut f32,
        /// Row stride.
        ld: usize,
    },
    /// bf16 values (the input of a bf16 layer).
    Bf16 {
        /// First element.
        ptr: *mut u16,
        /// Row stride.
        ld: usize,
    },
}

impl Store {
    /// The same store moved `rows` rows and `cols` columns on.
    ///
    /// # Safety
    /// The result stays inside the buffer the store addresses.
    pub(crate) unsafe fn offset(self, rows: usize, cols: usize) -> Store {
        // SAFETY: the caller's condition.
        unsafe {
            match self {
                Store::F32 { ptr, ld } => Store::F32 {
                    ptr: ptr.add(rows * ld + cols),
                    ld,
                },
                Store::Bf16 { ptr, ld } => Store::Bf16 {
                    ptr: ptr.add(rows * ld + cols),
                    ld,
                },
            }
        }
    }
}
