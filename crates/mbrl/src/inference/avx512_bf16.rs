//! The AVX512-BF16 micro-kernel: like [`crate::inference::avx512::tile`], but the panel and
//! the activations are bf16 pairs along k and each `vdpbf16ps` does two multiply-adds per
//! lane into f32 accumulators.

use std::arch::x86_64::*;

use crate::inference::avx512::{finish, LANES};
use crate::inference::tile_output::{Epilogue, Store};

/// One tile: `M` rows of bf16 activations `a` (row stride `lda` elements, `2 · kpairs` per
/// row) times a panel of `kpairs` bf16 row pairs × 16·V columns (interleaved per column),
/// then the f32 epilogue.
///
/// # Safety
/// The target has AVX-512F, BW, VL and BF16; `a` holds `M` rows of `2 · kpairs` values,
/// `panel` `kpairs · 32 · V` values, and [`finish`]'s conditions hold.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512bf16")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn tile<const M: usize, const V: usize>(
    kpairs: usize,
    a: *const u16,
    lda: usize,
    panel: *const u16,
    bias: *const f32,
    cols: usize,
    epilogue: Epilogue,
    store: Store,
) {
    // SAFETY (the loads): pair kp of the panel and the pair (i, 2kp..2kp+2) of `a` are
    // inside them (read unaligned); __m512i and __m512bh are both 64-byte vectors, any bits
    // valid.
    let b = |kp: usize| -> [__m512bh; V] {
        std::array::from_fn(|v| unsafe {
            std::mem::transmute(_mm512_loadu_si512(
                panel.add((kp * V + v) * 2 * LANES).cast(),
            ))
        })
    };
    let x = |i: usize, kp: usize| -> __m512bh {
        let pair = unsafe { a.add(i * lda + 2 * kp).cast::<i32>().read_unaligned() };
        unsafe { std::mem::transmute(_mm512_set1_epi32(pair)) }
    };
    // The first pair initialises the accumulators (kpairs ≥ 1 for a bf16 layer).
    let b0 = b(0);
    let mut acc: [[__m512; V]; M] = std::array::from_fn(|i| {
        let xi = x(i, 0);
        std::array::from_fn(|v| _mm512_dpbf16_ps(_mm512_setzero_ps(), xi, b0[v]))
    });
    for kp in 1..kpairs {
        let bk = b(kp);
        for (i, row) in acc.iter_mut().enumerate() {
            let xi = x(i, kp);
            for (r, &w) in row.iter_mut().zip(&bk) {
                *r = _mm512_dpbf16_ps(*r, xi, w);
            }
        }
    }
    // SAFETY: the caller's conditions.
    unsafe { finish::<M, V>(&acc, bias, cols, epilogue, store) };
}
