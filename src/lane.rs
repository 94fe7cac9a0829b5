//! The lane type the update rules are written over.
//!
//! Every arithmetic rule of the learner is one generic function over [`Lane`]: the reference
//! engine instantiates it with `f32` (one session), the batch engine with [`Wide`] (one
//! session per lane). Only IEEE-exact operations are used — add, subtract, multiply, divide,
//! max, compare, select, round — never fused multiply-add or approximate reciprocals, and
//! the exponential is our own polynomial ([`exp`]) rather than `libm`'s or `wide`'s, so
//! that both instantiations give the same bits.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Not, Sub};

use wide::{f32x16, f32x8, i32x16, i32x8};

/// The SIMD vector the batch engine steps sessions in: 16 lanes (two AVX2 registers here,
/// one AVX-512 register where the build enables it).
pub type Wide = f32x16;

/// How many sessions one [`Wide`] vector carries.
pub const WIDTH: usize = 16;

/// Arithmetic the update rules may use. Comparisons give a [`Lane::Mask`] (`bool` for
/// `f32`, an all-ones/all-zeros vector for SIMD).
pub trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    /// Sessions per value.
    const LANES: usize;

    fn splat(value: f32) -> Self;
    /// `self > other ? self : other`, so that every lane type agrees on signed zeros and NaN.
    fn max(self, other: Self) -> Self;
    /// `self < other ? self : other`.
    fn min(self, other: Self) -> Self;
    fn gt(self, other: Self) -> Self::Mask;
    fn lt(self, other: Self) -> Self::Mask;
    /// `self ≥ other`, false where either is NaN.
    fn ge(self, other: Self) -> Self::Mask;
    fn eq(self, other: Self) -> Self::Mask;
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;
    /// `select(mask, value, 0.0)`: `value` where the mask is set, `+0.0` elsewhere.
    fn masked(mask: Self::Mask, value: Self) -> Self;
    fn round_ties_even(self) -> Self;
    /// `2^n` for an integral `n` in `-126..=127`.
    fn pow2_int(self) -> Self;
    /// The mask as bits, lane `l` at bit `l`.
    fn mask_bits(mask: Self::Mask) -> u32;
}

impl Lane for f32 {
    type Mask = bool;
    const LANES: usize = 1;

    #[inline(always)]
    fn splat(value: f32) -> Self {
        value
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        if self > other {
            self
        } else {
            other
        }
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        if self < other {
            self
        } else {
            other
        }
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn select(mask: bool, if_true: Self, if_false: Self) -> Self {
        if mask {
            if_true
        } else {
            if_false
        }
    }
    #[inline(always)]
    fn masked(mask: bool, value: Self) -> Self {
        if mask {
            value
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn round_ties_even(self) -> Self {
        f32::round_ties_even(self)
    }
    #[inline(always)]
    fn pow2_int(self) -> Self {
        f32::from_bits(((self as i32 + 127) as u32) << 23)
    }
    #[inline(always)]
    fn mask_bits(mask: bool) -> u32 {
        u32::from(mask)
    }
}

/// [`Lane`] for a `wide` vector of `f32` whose integer twin is `$int`: [`Wide`], and the
/// 8-lane half the batch engine decides in.
macro_rules! wide_lane {
    ($float:ident, $int:ident, $lanes:expr) => {
        impl Lane for $float {
            type Mask = $float;
            const LANES: usize = $lanes;

            #[inline(always)]
            fn splat(value: f32) -> Self {
                $float::splat(value)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                // x86's MAXPS is exactly this rule, in one instruction per register (`wide`'s
                // `max` adds a NaN fix-up the rule does not want); elsewhere the rule is
                // spelled out.
                #[cfg(target_feature = "sse")]
                {
                    self.fast_max(other)
                }
                #[cfg(not(target_feature = "sse"))]
                {
                    self.simd_gt(other).select(self, other)
                }
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                // MINPS, as MAXPS for `max`.
                #[cfg(target_feature = "sse")]
                {
                    self.fast_min(other)
                }
                #[cfg(not(target_feature = "sse"))]
                {
                    self.simd_lt(other).select(self, other)
                }
            }
            #[inline(always)]
            fn gt(self, other: Self) -> Self {
                self.simd_gt(other)
            }
            #[inline(always)]
            fn lt(self, other: Self) -> Self {
                self.simd_lt(other)
            }
            #[inline(always)]
            fn ge(self, other: Self) -> Self {
                self.simd_ge(other)
            }
            #[inline(always)]
            fn eq(self, other: Self) -> Self {
                self.simd_eq(other)
            }
            #[inline(always)]
            fn select(mask: Self, if_true: Self, if_false: Self) -> Self {
                mask.select(if_true, if_false)
            }
            #[inline(always)]
            fn masked(mask: Self, value: Self) -> Self {
                // A mask lane is all ones or all zeros, so the AND keeps `value`'s bits or gives
                // +0.0: `select`'s result in one instruction per register, where a blend against
                // zero compiles to three (`benches/instructions.sh`).
                mask & value
            }
            #[inline(always)]
            fn round_ties_even(self) -> Self {
                $float::round_ties_even(self)
            }
            #[inline(always)]
            fn pow2_int(self) -> Self {
                // `self` is integral and in range, so the conversion needs no NaN or overflow
                // fix-ups.
                let biased = self.fast_round_int() + $int::splat(127);
                wide::bytemuck::cast(biased << 23u32)
            }
            #[inline(always)]
            fn mask_bits(mask: Self) -> u32 {
                mask.to_bitmask()
            }
        }
    };
}

wide_lane!(f32x16, i32x16, WIDTH);
wide_lane!(f32x8, i32x8, 8);

/// `e^x` for `x ≤ 0`, to about 2 ulp; inputs below −87 give `e^−87` (no denormals).
///
/// Cody–Waite range reduction `x = n·ln2 + r`, `|r| ≤ ln2/2`, then a degree-6 Taylor
/// polynomial for `e^r`, scaled by `2^n` through the exponent bits.
#[inline(always)]
pub fn exp<L: Lane>(x: L) -> L {
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split so that n·LN2_HI is exact for |n| ≤ 2^8.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.max(L::splat(-87.0));
    let n = (x * L::splat(LOG2_E)).round_ties_even();
    let r = x - n * L::splat(LN2_HI) - n * L::splat(LN2_LO);
    let mut p = L::splat(1.0 / 720.0);
    for c in [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = p * r + L::splat(c);
    }
    p * n.pow2_int()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_accurate_on_the_negative_axis() {
        let mut x = 0.0f32;
        while x > -87.0 {
            let ours = exp(x) as f64;
            let exact = (x as f64).exp();
            assert!(
                ((ours - exact) / exact).abs() < 5e-7,
                "exp({x}) = {ours}, want {exact}"
            );
            x -= 0.0137;
        }
        assert_eq!(exp(0.0f32), 1.0);
        assert!(exp(-1.0e30f32) > 0.0);
        assert!(exp(f32::NEG_INFINITY) > 0.0);
    }

    /// What the arbitration's bounds rest on ([`crate::learner::shaping`]): on every `f32` of
    /// `[−87, 0]` the exponential is within 5·10^−7 of `e^x` and at most 1, and `e^±0` is 1.
    /// About 10^9 values, some 30 s: `cargo test --release --lib -- --ignored exp_error`.
    #[test]
    #[ignore]
    fn exp_error_everywhere_on_the_clamped_axis() {
        assert_eq!(exp(0.0f32), 1.0);
        assert_eq!(exp(-0.0f32), 1.0);
        let last = (-87.0f32).to_bits();
        let mut worst = 0.0f64;
        let mut bits = (-0.0f32).to_bits();
        while bits <= last {
            let chunk: [f32; 16] =
                std::array::from_fn(|k| f32::from_bits((bits + k as u32).min(last)));
            let got = exp(Wide::new(chunk)).to_array();
            for (x, e) in chunk.into_iter().zip(got) {
                let exact = f64::from(x).exp();
                let error = ((f64::from(e) - exact) / exact).abs();
                worst = worst.max(error);
                assert!(error < 5e-7 && e <= 1.0, "exp({x}) = {e}, want {exact}");
            }
            bits += 16;
        }
        eprintln!("largest relative error on [-87, 0]: {worst:e}");
    }

    #[test]
    fn wide_lanes_match_scalar_bit_for_bit() {
        let inputs: Vec<f32> = (0..16 * 64)
            .map(|i| -(i as f32) * 0.0919 - 1e-3 * (i % 7) as f32)
            .collect();
        for chunk in inputs.chunks(WIDTH) {
            let lanes = exp(Wide::new(chunk.try_into().unwrap())).to_array();
            for (x, got) in chunk.iter().zip(lanes) {
                assert_eq!(exp(*x).to_bits(), got.to_bits(), "exp({x})");
            }
        }
    }

    #[test]
    fn max_and_min_agree_across_lane_types_on_signed_zeros_and_nan() {
        let values = [
            0.0f32,
            -0.0,
            1.5,
            -2.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            3.0,
        ];
        for a in values {
            // Opaque inputs, so that the instructions are tested rather than constant folding.
            let lanes = Lane::max(
                std::hint::black_box(Wide::splat(a)),
                std::hint::black_box(Wide::new(std::array::from_fn(|l| values[l % 8]))),
            );
            for (l, got) in lanes.to_array().into_iter().enumerate() {
                let want = Lane::max(std::hint::black_box(a), values[l % 8]);
                assert_eq!(got.to_bits(), want.to_bits(), "max({a}, {})", values[l % 8]);
            }
            let lanes = Lane::min(
                std::hint::black_box(Wide::splat(a)),
                std::hint::black_box(Wide::new(std::array::from_fn(|l| values[l % 8]))),
            );
            for (l, got) in lanes.to_array().into_iter().enumerate() {
                let want = Lane::min(std::hint::black_box(a), values[l % 8]);
                assert_eq!(got.to_bits(), want.to_bits(), "min({a}, {})", values[l % 8]);
            }
        }
        assert_eq!(Lane::max(0.0f32, -0.0).to_bits(), (-0.0f32).to_bits());
        assert!(Lane::max(f32::NAN, 1.0f32) == 1.0);
    }
}
