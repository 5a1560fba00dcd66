//! A circle in one of three axis-aligned planes, as a function of its phase angle
//! (P §VII-B; docs/reference-choices.md, Circle); and `kind = "circle"`, the spec it is built
//! from.

use serde::{Deserialize, Serialize};

use super::phase::{Direction, Jet, PhaseLaw, RampSpec, phase_law};
use super::spec::{CENTER_KEYS, TrajectoryError, default_center, point, within};
use crate::frames::Vec3;
use crate::scenario::bounds as b;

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

/// `kind = "circle"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CircleSpec {
    /// Centre, m (default `[0, 0, 2]`).
    pub center: [f64; 3],
    /// Radius, m (> 0, default 1.8 as in P §VII-B).
    pub radius: f64,
    /// Constant speed along the path, m/s (> 0). Default 4.0 (P §VII-B) when `ramp` is absent;
    /// must be absent when `ramp` is given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// The circle's plane (default horizontal).
    pub plane: Plane,
    /// Sense of travel (default counter-clockwise).
    pub direction: Direction,
    /// Phase angle at t = 0, rad, measured from the plane's first axis towards its second
    /// (default 0).
    pub phase: f64,
    /// Speed ramp instead of a constant speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp: Option<RampSpec>,
}

impl Default for CircleSpec {
    fn default() -> Self {
        Self {
            center: default_center(),
            radius: 1.8,
            speed: None,
            plane: Plane::default(),
            direction: Direction::default(),
            phase: 0.0,
            ramp: None,
        }
    }
}

impl CircleSpec {
    /// Checks every field and builds the circle and the phase law it is flown with.
    pub(crate) fn build(&self) -> Result<(Circle, PhaseLaw), TrajectoryError> {
        let center = point(&CENTER_KEYS, &b::CENTER, self.center)?;
        let radius = within(&b::RADIUS, self.radius)?;
        let phase = within(&b::PHASE, self.phase)?;
        let circle = Circle::new(center, radius, self.plane);
        // The speed along a circle is r |theta'|.
        let law = phase_law(self.speed, self.ramp, phase, self.direction.sign() / radius)?;
        Ok((circle, law))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The keys of a `[trajectory]` table of kind `circle`, without the `kind`.
    fn spec(text: &str) -> CircleSpec {
        match toml::from_str(text) {
            Ok(spec) => spec,
            Err(err) => panic!("should parse: {err}"),
        }
    }

    #[test]
    fn spec_parses_ramp_inline_table_with_defaults() {
        let spec = spec("ramp = { max_speed = 3.0 }\n");
        assert_eq!(spec.ramp, Some(RampSpec { max_speed: 3.0, duration: 30.0 }));
        assert_eq!(spec.speed, None);
    }

    #[test]
    fn spec_negative_radius_fails_naming_trajectory_radius() {
        let err = match spec("radius = -1.0\n").build() {
            Ok(built) => panic!("should fail, built {built:?}"),
            Err(err) => err,
        };
        assert!(matches!(err, TrajectoryError::InvalidValue { key: "trajectory.radius", value: -1.0, .. }));
        let message = err.to_string();
        assert!(message.contains("trajectory.radius"), "{message}");
        assert!(message.contains("-1"), "{message}");
        assert!(message.contains("> 0"), "{message}");
    }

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
