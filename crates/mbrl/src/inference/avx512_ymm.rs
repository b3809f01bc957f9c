//! The AVX-512 kernels' 8-wide tail panels, in ymm registers (AVX512VL): a layer of 200
//! columns is six panels of 32 and one of 8, and the last runs at the ymm rate instead of as
//! a 16-wide zmm panel half of whose lanes are padding. The same arithmetic as
//! [`crate::inference::avx512`] (f32) and [`crate::inference::avx512_bf16`], 8 lanes wide.

use std::arch::x86_64::*;

use crate::inference::tile_output::{Epilogue, Store};
use crate::model::fast_exp;

/// Lanes per vector.
pub const LANES: usize = 8;

/// e^x on 8 lanes, as [`crate::inference::avx512`]'s (`LOW`: degree 4).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn exp<const LOW: bool>(x: __m256) -> __m256 {
    let x = _mm256_min_ps(x, _mm256_set1_ps(fast_exp::MAX_ARG));
    let n = _mm256_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
        _mm256_mul_ps(x, _mm256_set1_ps(std::f32::consts::LOG2_E)),
    );
    let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(fast_exp::LN2_HI), x);
    let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(fast_exp::LN2_LO), r);
    let poly: &[f32] = if LOW {
        &fast_exp::POLY_LOW
    } else {
        &fast_exp::POLY
    };
    let mut p = _mm256_set1_ps(poly[0]);
    for &c in &poly[1..] {
        p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(c));
    }
    _mm256_scalef_ps(p, n)
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn activate<const LOW: bool>(v: __m256, epilogue: Epilogue) -> __m256 {
    match epilogue {
        Epilogue::Linear => v,
        Epilogue::Relu => _mm256_max_ps(v, _mm256_setzero_ps()),
        Epilogue::Silu | Epilogue::SiluBf16 => {
            let d = _mm256_add_ps(
                _mm256_set1_ps(1.0),
                exp::<LOW>(_mm256_sub_ps(_mm256_setzero_ps(), v)),
            );
            let r = _mm256_rcp14_ps(d);
            let r = if LOW {
                r
            } else {
                _mm256_mul_ps(r, _mm256_fnmadd_ps(d, r, _mm256_set1_ps(2.0)))
            };
            _mm256_mul_ps(v, r)
        }
    }
}

/// f32 → bf16, round to nearest even (finite inputs).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
fn to_bf16(v: __m256) -> __m128i {
    let bits = _mm256_castps_si256(v);
    let odd = _mm256_and_si256(_mm256_srli_epi32::<16>(bits), _mm256_set1_epi32(1));
    let rounded = _mm256_add_epi32(bits, _mm256_add_epi32(odd, _mm256_set1_epi32(0x7FFF)));
    _mm256_cvtepi32_epi16(_mm256_srli_epi32::<16>(rounded))
}

/// Bias, activation and a store of the first `cols` (≤ 8) columns of each of `M` rows.
///
/// # Safety
/// The target has AVX-512F, BW and VL; `bias` holds 8 values; `store` addresses `M` rows
/// of at least `cols` elements.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
unsafe fn finish<const M: usize>(
    acc: &[__m256; M],
    bias: *const f32,
    cols: usize,
    epilogue: Epilogue,
    store: Store,
) {
    // SAFETY (all blocks): the caller's conditions.
    let b = unsafe { _mm256_loadu_ps(bias) };
    let mask: __mmask8 = if cols >= LANES {
        0xFF
    } else {
        (1u8 << cols) - 1
    };
    match store {
        Store::F32 { ptr, ld } if epilogue == Epilogue::SiluBf16 => {
            for (i, &a) in acc.iter().enumerate() {
                let y = activate::<true>(_mm256_add_ps(a, b), epilogue);
                unsafe { _mm256_mask_storeu_ps(ptr.add(i * ld), mask, y) };
            }
        }
        Store::F32 { ptr, ld } => {
            for (i, &a) in acc.iter().enumerate() {
                let y = activate::<false>(_mm256_add_ps(a, b), epilogue);
                unsafe { _mm256_mask_storeu_ps(ptr.add(i * ld), mask, y) };
            }
        }
        Store::Bf16 { ptr, ld } => {
            for (i, &a) in acc.iter().enumerate() {
                let y = to_bf16(activate::<true>(_mm256_add_ps(a, b), epilogue));
                unsafe { _mm_mask_storeu_epi16(ptr.add(i * ld).cast(), mask, y) };
            }
        }
    }
}

/// An f32 tile: `M` rows of `a` (row stride `lda`) times an 8-wide packed panel of `k`
/// rows (`V` must be 1: the parameter is the dispatch's), then [`finish`].
///
/// # Safety
/// The target has AVX-512F, BW and VL; `a` holds `M` rows of `k` values, `panel` `8k`
/// values, and [`finish`]'s conditions hold.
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
    debug_assert_eq!(V, 1);
    // SAFETY (the loads): row kk of the panel and element (i, kk) of `a` are inside them.
    let b = |kk: usize| unsafe { _mm256_loadu_ps(panel.add(kk * LANES)) };
    let x = |i: usize, kk: usize| _mm256_set1_ps(unsafe { *a.add(i * lda + kk) });
    // The first step initialises the accumulators (k ≥ 1).
    let b0 = b(0);
    let mut acc: [__m256; M] = std::array::from_fn(|i| _mm256_mul_ps(x(i, 0), b0));
    for kk in 1..k {
        let bk = b(kk);
        for (i, r) in acc.iter_mut().enumerate() {
            *r = _mm256_fmadd_ps(x(i, kk), bk, *r);
        }
    }
    // SAFETY: the caller's conditions.
    unsafe { finish::<M>(&acc, bias, cols, epilogue, store) };
}

/// A bf16 tile: `M` rows of bf16 activations (row stride `lda`, `2 · kpairs` per row)
/// times an 8-wide panel of `kpairs` interleaved pairs (`V` must be 1), then [`finish`].
///
/// # Safety
/// The target has AVX-512F, BW, VL and BF16; `a` holds `M` rows of `2 · kpairs` values,
/// `panel` `16 · kpairs` values, and [`finish`]'s conditions hold.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512bf16")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn tile_bf16<const M: usize, const V: usize>(
    kpairs: usize,
    a: *const u16,
    lda: usize,
    panel: *const u16,
    bias: *const f32,
    cols: usize,
    epilogue: Epilogue,
    store: Store,
) {
    debug_assert_eq!(V, 1);
    // SAFETY (the loads): pair kp of the panel and the pair (i, 2kp..2kp+2) of `a` are
    // inside them; __m256i and __m256bh are both 32-byte vectors, any bits valid.
    let b = |kp: usize| -> __m256bh {
        unsafe { std::mem::transmute(_mm256_loadu_si256(panel.add(kp * 2 * LANES).cast())) }
    };
    let x = |i: usize, kp: usize| -> __m256bh {
        let pair = unsafe { a.add(i * lda + 2 * kp).cast::<i32>().read_unaligned() };
        unsafe { std::mem::transmute(_mm256_set1_epi32(pair)) }
    };
    // The first pair initialises the accumulators (kpairs ≥ 1).
    let b0 = b(0);
    let mut acc: [__m256; M] =
        std::array::from_fn(|i| _mm256_dpbf16_ps(_mm256_setzero_ps(), x(i, 0), b0));
    for kp in 1..kpairs {
        let bk = b(kp);
        for (i, r) in acc.iter_mut().enumerate() {
            *r = _mm256_dpbf16_ps(*r, x(i, kp), bk);
        }
    }
    // SAFETY: the caller's conditions.
    unsafe { finish::<M>(&acc, bias, cols, epilogue, store) };
}
