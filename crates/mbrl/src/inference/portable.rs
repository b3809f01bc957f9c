//! The portable kernel: matrixmultiply's sgemm (which picks its own SIMD at run time) on the
//! row-major weights, then a scalar bias + activation pass.

use crate::inference::tile_output::{Epilogue, Store};
use crate::model::fast_exp;

/// `n` rows of `input` (`n × k`) times `weights` (`k × dout`, row-major), plus `bias`, through
/// `epilogue`, into an f32 `store`.
///
/// # Safety
/// `bias` holds `dout` values; `store` is f32 and addresses `n` rows of `dout` elements that
/// do not overlap `input`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn layer(
    n: usize,
    k: usize,
    dout: usize,
    input: &[f32],
    weights: &[f32],
    bias: *const f32,
    epilogue: Epilogue,
    store: Store,
) {
    let Store::F32 { ptr, ld } = store else {
        debug_assert!(false, "the portable kernel stores f32");
        return;
    };
    assert!(
        input.len() >= n * k && weights.len() >= k * dout,
        "layer sizes"
    );
    // SAFETY: the slices hold n×k and k×dout elements (asserted), the store n rows of
    // stride ld ≥ dout (the caller's condition), and it does not alias them.
    unsafe {
        matrixmultiply::sgemm(
            n,
            k,
            dout,
            1.0,
            input.as_ptr(),
            k as isize,
            1,
            weights.as_ptr(),
            dout as isize,
            1,
            0.0,
            ptr,
            ld as isize,
            1,
        );
    }
    for i in 0..n {
        // SAFETY: row i of the store holds dout elements; the bias dout values.
        let (row, bias) = unsafe {
            (
                std::slice::from_raw_parts_mut(ptr.add(i * ld), dout),
                std::slice::from_raw_parts(bias, dout),
            )
        };
        for (v, b) in row.iter_mut().zip(bias) {
            let z = *v + b;
            *v = match epilogue {
                Epilogue::Linear => z,
                Epilogue::Silu | Epilogue::SiluBf16 => z / (1.0 + fast_exp::exp(-z)),
                Epilogue::Relu => z.max(0.0),
            };
        }
    }
}
