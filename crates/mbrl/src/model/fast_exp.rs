//! [`exp`]: a pure-arithmetic exponential for the SiLU activations.
//!
//! The platform `expf` is slower in the hot loop and may differ between libc versions, which
//! would break bit-identical lockstep runs across machines; this one is the same everywhere.

/// e^x for f32, relative error below 3e-7 (about two ulps) where the result is normal;
/// saturates below −87.3 (to about 1e-38) and above 88.3 (to about 2e38).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.3, 88.3);
    // x = n ln2 + r, |r| ≤ ln2 / 2; the rounding uses the 1.5·2^23 trick (no libm).
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const SHIFT: f32 = 12_582_912.0; // 1.5 · 2^23
    let n = (x * LOG2_E + SHIFT) - SHIFT;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // exp(r) by a degree-6 Taylor/minimax polynomial, Horner form.
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (0.166_666_67
                    + r * (0.041_666_668 + r * (0.008_333_334 + r * 0.001_388_889)))));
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
