//! A circle in one of three axis-aligned planes, as a function of its phase angle
//! (P §VII-B; docs/reference-choices.md, Circle).

use serde::{Deserialize, Serialize};

use super::phase::Jet;
use crate::frames::Vec3;

/// The plane a circle lies in, given by two orthonormal in-plane axes `(u, w)`; the phase
/// angle is measured from `u` towards `w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plane {
    /// `u = x_W`, `w = y_W` (the paper's circle).
    #[default]
    Horizontal,
    /// `u = x_W`, `w = z_W`.
    VerticalXz,
    /// `u = y_W`, `w = z_W`.
    VerticalYz,
}

impl Plane {
    /// The in-plane axes `(u, w)`.
    #[inline]
    pub(crate) fn axes(self) -> (Vec3, Vec3) {
        match self {
            Plane::Horizontal => (Vec3::x(), Vec3::y()),
            Plane::VerticalXz => (Vec3::x(), Vec3::z()),
            Plane::VerticalYz => (Vec3::y(), Vec3::z()),
        }
    }
}

/// `p(theta) = c + r (cos(theta) u + sin(theta) w)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Circle {
    center: Vec3,
    radius: f64,
    u: Vec3,
    w: Vec3,
}

impl Circle {
    /// A circle of `radius` (m) about `center` in `plane`.
    pub(crate) fn new(center: Vec3, radius: f64, plane: Plane) -> Self {
        let (u, w) = plane.axes();
        Self { center, radius, u, w }
    }

    /// The point and its derivatives with respect to theta: each derivative turns the radial
    /// vector by a further 90 degrees in the plane (docs/reference-choices.md, Circle), so they cycle
    /// `e, e_perp, -e, -e_perp, e`.
    #[inline]
    pub(crate) fn jet(&self, theta: f64) -> Jet {
        let (s, c) = theta.sin_cos();
        let radial = (self.u * c + self.w * s) * self.radius;
        let tangent = (self.w * c - self.u * s) * self.radius;
        Jet([self.center + radial, tangent, -radial, -tangent, radial])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_axes_are_orthonormal() {
        for plane in [Plane::Horizontal, Plane::VerticalXz, Plane::VerticalYz] {
            let (u, w) = plane.axes();
            assert!((u.norm() - 1.0).abs() < 1e-15);
            assert!((w.norm() - 1.0).abs() < 1e-15);
            assert!(u.dot(&w).abs() < 1e-15);
        }
    }

    #[test]
    fn circle_theta_derivatives_match_finite_differences() {
        let h = 1e-4;
        for plane in [Plane::Horizontal, Plane::VerticalXz, Plane::VerticalYz] {
            let circle = Circle::new(Vec3::new(1.0, -2.0, 3.0), 1.7, plane);
            for k in 0..20 {
                let theta = -3.0 + 0.37 * f64::from(k);
                let jet = circle.jet(theta);
                let (plus, minus) = (circle.jet(theta + h), circle.jet(theta - h));
                for n in 0..4 {
                    let fd = (plus.0[n] - minus.0[n]) / (2.0 * h);
                    let err = (fd - jet.0[n + 1]).norm();
                    assert!(err < 1e-7, "{plane:?} order {} err {err}", n + 1);
                }
            }
        }
    }

    #[test]
    fn circle_point_lies_on_the_circle_at_phase_zero_along_u() {
        let circle = Circle::new(Vec3::new(0.0, 0.0, 2.0), 1.8, Plane::VerticalYz);
        let p = circle.jet(0.0).0[0];
        assert!((p - Vec3::new(0.0, 1.8, 2.0)).norm() < 1e-15);
    }
}
