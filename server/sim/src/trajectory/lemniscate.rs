//! The horizontal Gerono lemniscate of P §VII-B, as a function of its phase `phi`; and
//! `kind = "lemniscate"`, the spec it is built from.

use std::f64::consts::SQRT_2;

use serde::{Deserialize, Serialize};

use super::phase::{Jet, PhaseLaw, RampSpec, phase_law};
use super::spec::{CENTER_KEYS, TrajectoryError, default_center, point, within};
use crate::frames::Vec3;
use crate::scenario::bounds as b;

/// `x = a cos(phi)`, `y = a sin(phi) cos(phi) = (a/2) sin(2 phi)` about a centre, in the
/// horizontal plane (P §VII-B uses a = 2 and phi = sqrt(2) t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lemniscate {
    center: Vec3,
    size: f64,
}

impl Lemniscate {
    /// A lemniscate of half-width `size` (the `a` above, m) about `center`.
    pub(crate) fn new(center: Vec3, size: f64) -> Self {
        Self { center, size }
    }

    /// `max |df/dphi|`: with `s = sin^2(phi)`, `|df/dphi|^2 = a^2 (s + (1 - 2 s)^2)`, largest
    /// at `s = 1` (phi = pi/2, the crossing point) where it is `2 a^2`.
    #[inline]
    pub(crate) fn max_speed_per_phase_rate(&self) -> f64 {
        self.size * SQRT_2
    }

    /// The point and its derivatives with respect to phi.
    #[inline]
    pub(crate) fn jet(&self, phi: f64) -> Jet {
        let a = self.size;
        let (s1, c1) = phi.sin_cos();
        let (s2, c2) = (2.0 * phi).sin_cos();
        // x = a cos(phi): derivatives cycle -sin, -cos, sin, cos.
        // y = (a/2) sin(2 phi): each derivative brings a factor 2 and a quarter turn.
        Jet([
            self.at(c1, s2),
            Vec3::new(-a * s1, a * c2, 0.0),
            Vec3::new(-a * c1, -2.0 * a * s2, 0.0),
            Vec3::new(a * s1, -4.0 * a * c2, 0.0),
            Vec3::new(a * c1, 8.0 * a * s2, 0.0),
        ])
    }

    /// The point alone: `jet(phi).0[0]` bit for bit.
    #[inline]
    pub(crate) fn point(&self, phi: f64) -> Vec3 {
        self.at(phi.cos(), (2.0 * phi).sin())
    }

    /// The point from `cos(phi)` and `sin(2 phi)`.
    #[inline]
    fn at(&self, c1: f64, s2: f64) -> Vec3 {
        let a = self.size;
        self.center + Vec3::new(a * c1, 0.5 * a * s2, 0.0)
    }
}

/// `kind = "lemniscate"`: `x = a cos(phi)`, `y = a sin(phi) cos(phi)` about `center`, in the
/// horizontal plane, with `phi` increasing from 0 at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LemniscateSpec {
    /// Centre, m (default `[0, 0, 2]`).
    pub center: [f64; 3],
    /// Half-width `a`, m (> 0, default 2.0 as in P §VII-B).
    pub size: f64,
    /// Maximum speed along the path (reached at the crossing), m/s (> 0). Default 4.0, which
    /// with size 2 gives the paper's phi = sqrt(2) t; must be absent when `ramp` is given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Ramp of the maximum speed instead of a constant one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp: Option<RampSpec>,
}

impl Default for LemniscateSpec {
    fn default() -> Self {
        Self { center: default_center(), size: 2.0, speed: None, ramp: None }
    }
}

impl LemniscateSpec {
    /// Checks every field and builds the curve and the phase law it is flown with.
    pub(crate) fn build(&self) -> Result<(Lemniscate, PhaseLaw), TrajectoryError> {
        let center = point(&CENTER_KEYS, &b::CENTER, self.center)?;
        let size = within(&b::SIZE, self.size)?;
        let curve = Lemniscate::new(center, size);
        // `speed` is the maximum speed, a sqrt(2) |phi'| (P §VII-B: a = 2, speed 4 gives
        // phi' = sqrt(2)).
        let law = phase_law(self.speed, self.ramp, 0.0, 1.0 / curve.max_speed_per_phase_rate())?;
        Ok((curve, law))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lemniscate_phi_derivatives_match_finite_differences() {
        let h = 1e-4;
        let curve = Lemniscate::new(Vec3::new(0.5, 0.0, 2.0), 2.0);
        for k in 0..30 {
            let phi = -4.0 + 0.29 * f64::from(k);
            let jet = curve.jet(phi);
            let (plus, minus) = (curve.jet(phi + h), curve.jet(phi - h));
            for n in 0..4 {
                let fd = (plus.0[n] - minus.0[n]) / (2.0 * h);
                let err = (fd - jet.0[n + 1]).norm();
                assert!(err < 1e-6, "order {} err {err}", n + 1);
            }
        }
    }

    #[test]
    fn lemniscate_max_phase_speed_is_a_sqrt2_at_the_crossing() {
        let curve = Lemniscate::new(Vec3::zeros(), 2.0);
        let mut max = 0.0_f64;
        for k in 0..=100_000 {
            let phi = std::f64::consts::TAU * f64::from(k) / 100_000.0;
            max = max.max(curve.jet(phi).0[1].norm());
        }
        assert!((max - curve.max_speed_per_phase_rate()).abs() < 1e-9);
        let at_crossing = curve.jet(std::f64::consts::FRAC_PI_2).0[1].norm();
        assert!((at_crossing - 2.0 * SQRT_2).abs() < 1e-12);
    }
}
