//! The sine and cosine of two angles at once, in one SIMD register: what a sample of the
//! random trajectory spends most of its time on (`random.rs`).
//!
//! The method is Cephes' `sin.c`, as Agner Fog's vector class library writes it for lanes:
//! the angle less the nearest multiple j of pi/2 (Cody and Waite's reduction, pi/2 in three
//! parts), then the minimax polynomials of degree 13 (sine) and 14 (cosine) on
//! [-pi/4, pi/4], and j mod 4 picking which of the two, and which sign, each result is.
//! `wide::f64x2::sin_cos` is the same method; this one takes the quadrant from the bits of the
//! rounded multiple instead of converting it to an integer lane by lane, which SSE2 cannot do
//! in a register, and leaves out the overflow and non-finite handling it does not need.
//! Angles beyond [`LANE_RANGE`] (and NaN) go to libm.
//!
//! The results are within about one unit in the last place of libm's (`tests` below).

#![allow(clippy::excessive_precision, reason = "Cephes' constants as published, to be checked against them")]

use bytemuck::cast;
use wide::{f64x2, u64x2};

/// Largest |angle| reduced in lanes. Up to here j has at most 20 bits, so the largest product
/// of the reduction, j times the first part of pi/2 (24 bits), is exact. A random trajectory's
/// phase reaches about 2 pi duration / period: under 100 for every shipped scenario.
pub(crate) const LANE_RANGE: f64 = 1e6;

/// 1.5 x 2^52: adding it to |y| < 2^51 rounds y to an integer j (ties to even) and leaves
/// j + 2^51 in the low bits of the sum, whose last two are j mod 4.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

// pi/2 = DP1 + DP2 + DP3 (Cephes), DP1 with 24 significant bits.
const DP1: f64 = 7.853981554508209228515625E-1 * 2.0;
const DP2: f64 = 7.94662735614792836714E-9 * 2.0;
const DP3: f64 = 3.06161699786838294307E-17 * 2.0;

const SIN: [f64; 6] = [
    -1.66666666666666307295E-1,
    8.33333333332211858878E-3,
    -1.98412698295895385996E-4,
    2.75573136213857245213E-6,
    -2.50507477628578072866E-8,
    1.58962301576546568060E-10,
];
const COS: [f64; 6] = [
    4.16666666666665929218E-2,
    -1.38888888888730564116E-3,
    2.48015872888517045348E-5,
    -2.75573141792967388112E-7,
    2.08757008419747316778E-9,
    -1.13585365213876817300E-11,
];

/// `(sin theta, cos theta)` of both lanes.
#[inline]
pub(crate) fn sin_cos(theta: f64x2) -> (f64x2, f64x2) {
    let [a, b] = theta.to_array();
    // Written so that NaN fails it too.
    if !(a.abs() <= LANE_RANGE && b.abs() <= LANE_RANGE) {
        let ((sa, ca), (sb, cb)) = (a.sin_cos(), b.sin_cos());
        return (f64x2::new([sa, sb]), f64x2::new([ca, cb]));
    }
    let rounder = f64x2::splat(ROUNDER);
    let shifted = theta * f64x2::splat(std::f64::consts::FRAC_2_PI) + rounder;
    let quadrant: u64x2 = cast(shifted);
    let j = shifted - rounder;
    let x = theta - j * f64x2::splat(DP1) - j * f64x2::splat(DP2) - j * f64x2::splat(DP3);

    let x2 = x * x;
    let s = x + x * x2 * horner(x2, &SIN);
    let c = (f64x2::ONE - f64x2::splat(0.5) * x2) + x2 * x2 * horner(x2, &COS);

    // j mod 4 = 0, 1, 2, 3: sin is s, c, -s, -c and cos is c, -s, -c, s.
    let one = u64x2::splat(1);
    let odd = u64x2::ZERO - (quadrant & one);
    let (s, c): (u64x2, u64x2) = (cast(s), cast(c));
    let sin = (c & odd) | (s & !odd);
    let cos = (s & odd) | (c & !odd);
    let sin_sign = (quadrant & u64x2::splat(2)) << 62;
    let cos_sign = ((quadrant + one) & u64x2::splat(2)) << 62;
    (cast(sin ^ sin_sign), cast(cos ^ cos_sign))
}

/// `k[0] + k[1] y + ... + k[5] y^5`.
#[inline]
fn horner(y: f64x2, k: &[f64; 6]) -> f64x2 {
    k.iter().rev().fold(f64x2::ZERO, |acc, &k| acc * y + f64x2::splat(k))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lanes(a: f64, b: f64) -> ([f64; 2], [f64; 2]) {
        let (s, c) = sin_cos(f64x2::new([a, b]));
        (s.to_array(), c.to_array())
    }

    /// Against libm over [-25, 100] rad, finely and in every quadrant, both lanes: within
    /// 2 eps of libm's value (2 eps absolute near zero). A wrong quadrant, sign, swap or
    /// polynomial term is off by far more.
    #[test]
    fn within_an_ulp_of_libm() {
        let mut differ = 0;
        for k in -100_000..400_000 {
            let theta = 2.5e-4 * f64::from(k) + 1e-9 * f64::from(k % 7);
            let other = -0.5 * theta + 0.1;
            let (s, c) = lanes(theta, other);
            for (lane, t) in [theta, other].into_iter().enumerate() {
                let (s0, c0) = t.sin_cos();
                for (got, want) in [(s[lane], s0), (c[lane], c0)] {
                    assert!((got - want).abs() <= 2.0 * f64::EPSILON * want.abs().max(1.0), "{t}: {got} vs {want}");
                    differ += usize::from(got != want);
                }
            }
        }
        // Not libm in disguise: the test would pass trivially if it were.
        assert!(differ > 1000, "{differ}");
    }

    /// Near the range's end, the reduction is still exact enough; beyond it and for NaN and
    /// infinities, libm answers (either lane alone out of range sends both).
    #[test]
    fn large_and_non_finite_angles() {
        for theta in [LANE_RANGE, -LANE_RANGE, 0.999 * LANE_RANGE, 12_345.678_9] {
            let (s, c) = lanes(theta, 1.0);
            assert!((s[0] - theta.sin()).abs() < 1e-15 && (c[0] - theta.cos()).abs() < 1e-15, "{theta}");
        }
        for theta in [1.5 * LANE_RANGE, 1e300, -1e20] {
            let (s, c) = lanes(0.5, theta);
            assert_eq!((s, c), ([0.5f64.sin(), theta.sin()], [0.5f64.cos(), theta.cos()]), "{theta}");
        }
        let (s, c) = lanes(f64::NAN, f64::INFINITY);
        assert!(s.iter().chain(&c).all(|v| v.is_nan()));
    }

    /// The exact points: sin 0 = 0 (of either sign: -0 gives +0 here, as no caller cares),
    /// cos 0 = 1, and the quarter turns round to within an eps of 0 and +-1.
    #[test]
    fn zeros_and_quarter_turns() {
        let (s, c) = lanes(0.0, -0.0);
        assert_eq!((s, c), ([0.0, 0.0], [1.0, 1.0]));
        for k in -8..8 {
            let theta = f64::from(k) * std::f64::consts::FRAC_PI_2;
            let (s, c) = lanes(theta, theta);
            let (s0, c0) = theta.sin_cos();
            assert!((s[0] - s0).abs() <= f64::EPSILON && (c[0] - c0).abs() <= f64::EPSILON, "{k}");
        }
    }
}
