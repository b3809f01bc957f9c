//! The AVX-512 f32 micro-kernel: a tile of up to [`MR`] rows × 32 (or 16) columns kept in 24
//! zmm accumulators over the whole k loop, then bias + activation applied in registers and
//! stored once (as f32, or rounded to bf16 for a bf16 layer that reads it next).

use std::arch::x86_64::*;

use crate::inference::tile_output::{Epilogue, Store};
use crate::model::fast_exp;

/// Rows per tile.
pub const MR: usize = 12;
/// Lanes per vector.
pub const LANES: usize = 16;

/// e^x on 16 lanes: the polynomial of [`crate::model::fast_exp::exp`] with FMAs, 2^n by
/// `vscalefps`; `LOW`: degree 4 (relative error 4e-5, for values rounded to bf16 next,
/// whose own rounding is 2e-3).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn exp<const LOW: bool>(x: __m512) -> __m512 {
    // Clamped above only: below, vscalefps underflows to 0; above, e^x = inf would make
    // the Newton step of the reciprocal inf · 0.
    let x = _mm512_min_ps(x, _mm512_set1_ps(fast_exp::MAX_ARG));
    let n = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
        _mm512_mul_ps(x, _mm512_set1_ps(std::f32::consts::LOG2_E)),
    );
    let r = _mm512_fnmadd_ps(n, _mm512_set1_ps(fast_exp::LN2_HI), x);
    let r = _mm512_fnmadd_ps(n, _mm512_set1_ps(fast_exp::LN2_LO), r);
    let poly: &[f32] = if LOW {
        &fast_exp::POLY_LOW
    } else {
        &fast_exp::POLY
    };
    let mut p = _mm512_set1_ps(poly[0]);
    for &c in &poly[1..] {
        p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(c));
    }
    _mm512_scalef_ps(p, n)
}

/// The activation of one vector; `LOW`: to 1e-4 (for a bf16 store).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn activate<const LOW: bool>(v: __m512, epilogue: Epilogue) -> __m512 {
    match epilogue {
        Epilogue::Linear => v,
        Epilogue::Relu => _mm512_max_ps(v, _mm512_setzero_ps()),
        Epilogue::Silu | Epilogue::SiluBf16 => {
            // v · 1/(1 + e^−v), the reciprocal by rcp14 (2^−14) and, for f32, one Newton
            // step (≈ 2^−23).
            let d = _mm512_add_ps(
                _mm512_set1_ps(1.0),
                exp::<LOW>(_mm512_sub_ps(_mm512_setzero_ps(), v)),
            );
            let r = _mm512_rcp14_ps(d);
            let r = if LOW {
                r
            } else {
                _mm512_mul_ps(r, _mm512_fnmadd_ps(d, r, _mm512_set1_ps(2.0)))
            };
            _mm512_mul_ps(v, r)
        }
    }
}

/// f32 → bf16, round to nearest even (finite inputs), as `vcvtneps2bf16` would.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn to_bf16(v: __m512) -> __m256i {
    let bits = _mm512_castps_si512(v);
    let odd = _mm512_and_si512(_mm512_srli_epi32::<16>(bits), _mm512_set1_epi32(1));
    let rounded = _mm512_add_epi32(bits, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7FFF)));
    _mm512_cvtepi32_epi16(_mm512_srli_epi32::<16>(rounded))
}

/// Applies the epilogue to a tile's accumulators and stores the first `cols` columns of each
/// row (`cols` ≤ 16·V).
///
/// # Safety
/// The target has AVX-512F, BW and VL; `store` addresses `M` rows of at least `cols` elements.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
pub unsafe fn finish<const M: usize, const V: usize>(
    acc: &[[__m512; V]; M],
    bias: *const f32,
    cols: usize,
    epilogue: Epilogue,
    store: Store,
) {
    // SAFETY (all blocks): the bias holds 16·V padded values; `store` covers the rows and
    // the masked columns, as the caller guarantees.
    let mut b = [_mm512_setzero_ps(); V];
    for (v, bv) in b.iter_mut().enumerate() {
        *bv = unsafe { _mm512_loadu_ps(bias.add(v * LANES)) };
    }
    let mask = |c0: usize| -> __mmask16 {
        if cols - c0 >= LANES {
            0xFFFF
        } else {
            (1u16 << (cols - c0)) - 1
        }
    };
    match store {
        Store::F32 { ptr, ld } if epilogue == Epilogue::SiluBf16 => {
            for (i, row) in acc.iter().enumerate() {
                for (v, &a) in row.iter().enumerate().take(cols.div_ceil(LANES)) {
                    let c0 = v * LANES;
                    let y = activate::<true>(_mm512_add_ps(a, b[v]), epilogue);
                    unsafe { _mm512_mask_storeu_ps(ptr.add(i * ld + c0), mask(c0), y) };
                }
            }
        }
        Store::F32 { ptr, ld } => {
            for (i, row) in acc.iter().enumerate() {
                for (v, &a) in row.iter().enumerate().take(cols.div_ceil(LANES)) {
                    let c0 = v * LANES;
                    let y = activate::<false>(_mm512_add_ps(a, b[v]), epilogue);
                    unsafe { _mm512_mask_storeu_ps(ptr.add(i * ld + c0), mask(c0), y) };
                }
            }
        }
        Store::Bf16 { ptr, ld } => {
            for (i, row) in acc.iter().enumerate() {
                for (v, &a) in row.iter().enumerate().take(cols.div_ceil(LANES)) {
                    let c0 = v * LANES;
                    let y = to_bf16(activate::<true>(_mm512_add_ps(a, b[v]), epilogue));
                    unsafe { _mm256_mask_storeu_epi16(ptr.add(i * ld + c0).cast(), mask(c0), y) };
                }
            }
        }
    }
}

/// One tile: `M` rows of `a` (row stride `lda`) times a packed panel of `k` rows × 16·V
/// columns, then [`finish`].
///
/// # Safety
/// The target has AVX-512F, BW and VL; `a` holds `M` rows of `k` values, `panel` `k · 16 · V` values,
/// and [`finish`]'s conditions hold.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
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
    let b = |kk: usize| -> [__m512; V] {
        std::array::from_fn(|v| unsafe { _mm512_loadu_ps(panel.add((kk * V + v) * LANES)) })
    };
    let x = |i: usize, kk: usize| _mm512_set1_ps(unsafe { *a.add(i * lda + kk) });
    // The first step initialises the accumulators (no zeroed array for the compiler to
    // keep in memory); k ≥ 1 for every layer.
    let b0 = b(0);
    let mut acc: [[__m512; V]; M] = std::array::from_fn(|i| {
        let xi = x(i, 0);
        std::array::from_fn(|v| _mm512_mul_ps(xi, b0[v]))
    });
    for kk in 1..k {
        let bk = b(kk);
        for (i, row) in acc.iter_mut().enumerate() {
            let xi = x(i, kk);
            for (r, &bv) in row.iter_mut().zip(&bk) {
                *r = _mm512_fmadd_ps(xi, bv, *r);
            }
        }
    }
    // SAFETY: the caller's conditions.
    unsafe { finish::<M, V>(&acc, bias, cols, epilogue, store) };
}
