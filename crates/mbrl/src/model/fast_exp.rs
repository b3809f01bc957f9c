//! [`exp`]: a pure-arithmetic exponential for the SiLU activations.
//!
//! The platform `expf` is slower in the hot loop and may differ between libc versions, which
//! would break bit-identical lockstep runs across machines; this one is the same everywhere.

/// The polynomial of e^r on |r| ≤ ln2 / 2, highest degree first (Horner): one definition
/// for the scalar exp and every SIMD kernel's.
pub const POLY: [f32; 7] = [
    0.001_388_889,
    0.008_333_334,
    0.041_666_668,
    0.166_666_67,
    0.5,
    1.0,
    1.0,
];
/// Degree 4 of the same (relative error 4e-5): for values rounded to bf16 next.
pub const POLY_LOW: [f32; 5] = [0.041_666_668, 0.166_666_67, 0.5, 1.0, 1.0];
/// ln 2 in two parts, for an exact range reduction x − n ln 2.
pub const LN2_HI: f32 = 0.693_145_75;
/// See [`LN2_HI`].
pub const LN2_LO: f32 = 1.428_606_8e-6;
/// The largest argument whose e^x is finite in f32 (with margin).
pub const MAX_ARG: f32 = 88.3;
/// The smallest argument whose e^x is normal in f32 (with margin).
pub const MIN_ARG: f32 = -87.3;

/// e^x for f32, relative error below 3e-7 (about two ulps) where the result is normal;
/// saturates below −87.3 (to about 1e-38) and above 88.3 (to about 2e38).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(MIN_ARG, MAX_ARG);
    // x = n ln2 + r, |r| ≤ ln2 / 2; the rounding uses the 1.5·2^23 trick (no libm).
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    const SHIFT: f32 = 12_582_912.0; // 1.5 · 2^23
    let n = (x * LOG2_E + SHIFT) - SHIFT;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // exp(r) by the degree-6 polynomial, Horner form.
    let mut p = POLY[0];
    for c in &POLY[1..] {
        p = p * r + c;
    }
    // Scale by 2^n through the exponent bits (n in −126..=127 after the clamp).
    let bits = ((n as i32 + 127) as u32) << 23;
    p * f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_platform_exp_to_a_few_ulps() {
        let mut worst: f32 = 0.0;
        let mut x = -87.0f32;
        while x < 88.0 {
            let rel = ((exp(x) - x.exp()) / x.exp()).abs();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 3e-7, "worst relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-1000.0), exp(-87.3));
        assert!(exp(1000.0).is_finite());
    }
}
