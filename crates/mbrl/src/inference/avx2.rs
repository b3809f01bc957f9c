//! The AVX2 + FMA f32 micro-kernel: a tile of up to [`MR`] rows × 16 (or 8) columns in 12
//! ymm accumulators, bias + activation applied in registers, stored once.

use std::arch::x86_64::*;

use crate::inference::tile_output::{Epilogue, Store};
use crate::model::fast_exp;

/// Rows per tile.
pub const MR: usize = 6;
/// Lanes per vector.
pub const LANES: usize = 8;

/// e^x on 8 lanes: the polynomial of [`crate::model::fast_exp::exp`] with FMAs, 2^n through
/// the exponent bits.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn exp(x: __m256) -> __m256 {
    let x = _mm256_min_ps(
        _mm256_max_ps(x, _mm256_set1_ps(fast_exp::MIN_ARG)),
        _mm256_set1_ps(fast_exp::MAX_ARG),
    );
    let n = _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm256_mul_ps(
        x,
        _mm256_set1_ps(std::f32::consts::LOG2_E),
    ));
    let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(fast_exp::LN2_HI), x);
    let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(fast_exp::LN2_LO), r);
    let mut p = _mm256_set1_ps(fast_exp::POLY[0]);
    for &c in &fast_exp::POLY[1..] {
        p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(c));
    }
    let scale = _mm256_slli_epi32::<23>(_mm256_add_epi32(
        _mm256_cvtps_epi32(n),
        _mm256_set1_epi32(127),
    ));
    _mm256_mul_ps(p, _mm256_castsi256_ps(scale))
}

#[target_feature(enable = "avx2,fma")]
#[inline]
fn activate(v: __m256, epilogue: Epilogue) -> __m256 {
    match epilogue {
        Epilogue::Linear => v,
        Epilogue::Relu => _mm256_max_ps(v, _mm256_setzero_ps()),
        Epilogue::Silu | Epilogue::SiluBf16 => {
            let d = _mm256_add_ps(
                _mm256_set1_ps(1.0),
                exp(_mm256_sub_ps(_mm256_setzero_ps(), v)),
            );
            // rcp (12 bits) and one Newton step (≈ 2^−22).
            let r = _mm256_rcp_ps(d);
            let r = _mm256_mul_ps(r, _mm256_fnmadd_ps(d, r, _mm256_set1_ps(2.0)));
            _mm256_mul_ps(v, r)
        }
    }
}

/// One tile: `M` rows of `a` (row stride `lda`) times a packed panel of `k` rows × 8·V
/// columns, then bias, activation and a store of the first `cols` columns (f32 only).
///
/// # Safety
/// The target has AVX2 and FMA; `a` holds `M` rows of `k` values, `panel` `k · 8 · V`,
/// `bias` 8·V values, and `store` is f32 and addresses `M` rows of `cols` elements.
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn tile<const M: usize, const V: usize>(
    k: usize,
    a: *const f32,
    lda: usize,
    panel: *const f32,
    bias: *const f32,
    cols: usize,
    epilogue: Epilogue,
    store: Store,
) {
    // SAFETY (the loads): row kk of the panel and element (i, kk) of `a` are inside them.
    let b = |kk: usize| -> [__m256; V] {
        std::array::from_fn(|v| unsafe { _mm256_loadu_ps(panel.add((kk * V + v) * LANES)) })
    };
    let x = |i: usize, kk: usize| _mm256_set1_ps(unsafe { *a.add(i * lda + kk) });
    // The first step initialises the accumulators (k ≥ 1 for every layer).
    let b0 = b(0);
    let mut acc: [[__m256; V]; M] = std::array::from_fn(|i| {
        let xi = x(i, 0);
        std::array::from_fn(|v| _mm256_mul_ps(xi, b0[v]))
    });
    for kk in 1..k {
        let bk = b(kk);
        for (i, row) in acc.iter_mut().enumerate() {
            let xi = x(i, kk);
            for (r, &bv) in row.iter_mut().zip(&bk) {
                *r = _mm256_fmadd_ps(xi, bv, *r);
            }
        }
    }
    let Store::F32 { ptr, ld } = store else {
        debug_assert!(false, "bf16 layers run on AVX-512 only");
        return;
    };
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for (i, row) in acc.iter().enumerate() {
        for (v, &a) in row.iter().enumerate() {
            let c0 = v * LANES;
            if c0 >= cols {
                break;
            }
            // SAFETY: the bias holds 8·V values; the masked store stays inside row i's
            // `cols` columns.
            unsafe {
                let y = activate(_mm256_add_ps(a, _mm256_loadu_ps(bias.add(c0))), epilogue);
                let out = ptr.add(i * ld + c0);
                if cols - c0 >= LANES {
                    _mm256_storeu_ps(out, y);
                } else {
                    let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32((cols - c0) as i32), lane);
                    _mm256_maskstore_ps(out, mask, y);
                }
            }
        }
    }
}
