//! This CPU's roofs against what the kernels reach, on one thread: register-only loops of
//! independent multiply-adds (f32 FMA in zmm and in ymm, AVX512-BF16 dot products: no
//! memory, no dependency stalls), and one 200 × 200 layer of 96 rows (the planner's block)
//! through each kernel's packed tiles, without and with the SiLU epilogue.
//!
//! `cargo run --release -p mbrl --example kernel_roof`
//!
//! Prints a table and, last, `BENCH kernel_roof fma512=… fma256=… dpbf16=… layer_f32=…
//! layer_bf16=…` (GFLOP/s per core; 0 where the CPU lacks the instructions).

use std::time::Instant;

use mbrl::inference::kernel::Kernel;
use mbrl::inference::packed_layer::{bf16, Format, PackedLayer};
use mbrl::inference::tile_output::{Epilogue, Store};
use mbrl::model::ensemble_mlp::Layer;

#[cfg(target_arch = "x86_64")]
mod loops {
    use std::arch::x86_64::*;

    /// 16 independent zmm FMA chains (more than the latency needs, few enough to stay in
    /// registers), `n` rounds; returns a value so the work stays.
    #[target_feature(enable = "avx512f")]
    pub fn fma512(n: usize) -> f32 {
        let mut a = [_mm512_set1_ps(1.0); 16];
        let (b, c) = (_mm512_set1_ps(0.999_999), _mm512_set1_ps(1e-7));
        for _ in 0..n {
            for x in a.iter_mut() {
                *x = _mm512_fmadd_ps(*x, b, c);
            }
        }
        a.iter().map(|&x| _mm512_reduce_add_ps(x)).sum()
    }

    /// 12 independent ymm FMA chains.
    #[target_feature(enable = "avx2,fma")]
    pub fn fma256(n: usize) -> f32 {
        let mut a = [_mm256_set1_ps(1.0); 12];
        let (b, c) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
        for _ in 0..n {
            for x in a.iter_mut() {
                *x = _mm256_fmadd_ps(*x, b, c);
            }
        }
        let mut out = [0.0f32; 8];
        let s = a
            .iter()
            .fold(_mm256_setzero_ps(), |s, &x| _mm256_add_ps(s, x));
        // SAFETY: `out` holds 8 floats.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), s) };
        out.iter().sum()
    }

    /// 16 independent zmm bf16 dot-product chains (each 32 multiply-adds).
    #[target_feature(enable = "avx512f,avx512bf16")]
    pub fn dpbf16(n: usize) -> f32 {
        let mut a = [_mm512_set1_ps(1.0); 16];
        // SAFETY: any bits are a valid __m512bh.
        let (b, c): (__m512bh, __m512bh) = unsafe {
            (
                std::mem::transmute::<__m512i, __m512bh>(_mm512_set1_epi32(0x3f80_3f80)),
                std::mem::transmute::<__m512i, __m512bh>(_mm512_set1_epi32(0x3380_3380)),
            )
        };
        for _ in 0..n {
            for x in a.iter_mut() {
                *x = _mm512_dpbf16_ps(*x, b, c);
            }
        }
        a.iter().map(|&x| _mm512_reduce_add_ps(x)).sum()
    }
}

/// GFLOP/s of `f(n)` doing `flops_per_round` per round, best of 3.
fn rate(flops_per_round: f64, f: impl Fn(usize) -> f32) -> f64 {
    let n = 20_000_000;
    (0..3)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f(n));
            flops_per_round * n as f64 / t.elapsed().as_secs_f64() / 1e9
        })
        .fold(0.0, f64::max)
}

/// GFLOP/s of one 200 × 200 layer over 96 rows on `kernel`, best of 3.
fn layer(kernel: Kernel, epilogue: Epilogue) -> f64 {
    let (k, n, rows) = (200, 200, 96);
    let l = Layer {
        in_dim: k,
        out_dim: n,
        weights: (0..k * n)
            .map(|i| ((i * 7) % 13) as f32 * 0.01 - 0.06)
            .collect(),
        bias: vec![0.1; n],
    };
    let format = if kernel == Kernel::Avx512Bf16 {
        Format::Bf16
    } else {
        Format::F32
    };
    let p = PackedLayer::pack(&l, 1, kernel, format);
    let x: Vec<f32> = (0..rows * k)
        .map(|i| (i % 17) as f32 * 0.05 - 0.4)
        .collect();
    let xb: Vec<u16> = x.iter().map(|&v| bf16(v)).collect();
    let mut out = vec![0.0f32; rows * n];
    let reps = 2000;
    (0..3)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                let store = Store::F32 {
                    ptr: out.as_mut_ptr(),
                    ld: n,
                };
                // SAFETY: the kernel runs here (checked by the caller); the store addresses
                // `out`, rows × n elements.
                unsafe { p.run(0, &x, &xb, rows, p.bias(0), epilogue, store) };
            }
            std::hint::black_box(&out);
            (reps * rows * k * n * 2) as f64 / t.elapsed().as_secs_f64() / 1e9
        })
        .fold(0.0, f64::max)
}

fn main() {
    let has = |k: Kernel| k.missing_feature().is_none();
    #[cfg(target_arch = "x86_64")]
    let (fma512, fma256, dp) = (
        // SAFETY (each): called only where the CPU has the instructions.
        if has(Kernel::Avx512) {
            rate(16.0 * 32.0, |n| unsafe { loops::fma512(n) })
        } else {
            0.0
        },
        if has(Kernel::Avx2) {
            rate(12.0 * 16.0, |n| unsafe { loops::fma256(n) })
        } else {
            0.0
        },
        if has(Kernel::Avx512Bf16) {
            rate(16.0 * 64.0, |n| unsafe { loops::dpbf16(n) })
        } else {
            0.0
        },
    );
    #[cfg(not(target_arch = "x86_64"))]
    let (fma512, fma256, dp) = (0.0, 0.0, 0.0);
    println!("kernel_roof: one thread, GFLOP/s");
    println!("register-only loops: f32 FMA zmm {fma512:.1}, f32 FMA ymm {fma256:.1}, bf16 dot products zmm {dp:.1}");
    println!(
        "{:>12} {:>14} {:>14}",
        "kernel", "200x200 layer", "with SiLU"
    );
    let mut with_silu = std::collections::BTreeMap::new();
    for kernel in Kernel::ALL.into_iter().filter(|&k| has(k)) {
        let (lin, silu) = (
            layer(kernel, Epilogue::Linear),
            layer(kernel, Epilogue::Silu),
        );
        println!("{kernel:>12} {lin:>14.1} {silu:>14.1}");
        with_silu.insert(kernel.name(), silu);
    }
    let get = |k: &str| with_silu.get(k).copied().unwrap_or(0.0);
    println!(
        "BENCH kernel_roof fma512={fma512:.1} fma256={fma256:.1} dpbf16={dp:.1} layer_f32={:.1} layer_bf16={:.1}",
        get("avx512").max(get("avx2")),
        get("avx512-bf16")
    );
}
