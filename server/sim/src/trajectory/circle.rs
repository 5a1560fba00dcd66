//! A circle in a horizontal, vertical or tilted plane, as a function of its phase angle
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

/// The in-plane axes `(u, w)` of the horizontal plane turned by `tilt` (rad) about the
/// horizontal axis `k = (cos(azimuth), sin(azimuth), 0)`: `u = k`, which stays horizontal, and
/// `w = cos(tilt) (z_W x k) + sin(tilt) z_W`, which climbs with the tilt. A tilt of pi/2 about
/// azimuth 0 gives the axes of [`Plane::VerticalXz`], about azimuth pi/2 those of
/// [`Plane::VerticalYz`].
pub(crate) fn tilted_axes(tilt: f64, azimuth: f64) -> (Vec3, Vec3) {
    let (sin_a, cos_a) = azimuth.sin_cos();
    let (sin_t, cos_t) = tilt.sin_cos();
    let k = Vec3::new(cos_a, sin_a, 0.0);
    let across = Vec3::new(-sin_a, cos_a, 0.0); // z_W x k
    (k, across * cos_t + Vec3::z() * sin_t)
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
    /// A circle of `radius` (m) about `center` in the plane of the orthonormal axes `(u, w)`.
    pub(crate) fn new(center: Vec3, radius: f64, (u, w): (Vec3, Vec3)) -> Self {
        Self { center, radius, u, w }
    }

    /// The point and its derivatives with respect to theta: each derivative turns the radial
    /// vector by a further 90 degrees in the plane (docs/reference-choices.md, Circle), so they cycle
    /// `e, e_perp, -e, -e_perp, e`.
    #[inline]
    pub(crate) fn jet(&self, theta: f64) -> Jet {
        let (s, c) = theta.sin_cos();
        let radial = self.radial(s, c);
        let tangent = (self.w * c - self.u * s) * self.radius;
        Jet([self.center + radial, tangent, -radial, -tangent, radial])
    }

    /// The point alone: `jet(theta).0[0]` bit for bit.
    #[inline]
    pub(crate) fn point(&self, theta: f64) -> Vec3 {
        let (s, c) = theta.sin_cos();
        self.center + self.radial(s, c)
    }

    /// `r (cos(theta) u + sin(theta) w)` from `sin(theta)` and `cos(theta)`.
    #[inline]
    fn radial(&self, s: f64, c: f64) -> Vec3 {
        (self.u * c + self.w * s) * self.radius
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
    /// Tilt of the plane, rad: the horizontal plane turned by this angle about the horizontal
    /// axis at `tilt_axis`, so that pi/2 is vertical. Only with `plane = "horizontal"`;
    /// default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tilt: Option<f64>,
    /// Azimuth of the tilt axis, rad from x_W towards y_W (default 0: the axis is x_W). The
    /// phase is measured from this axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tilt_axis: Option<f64>,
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
            tilt: None,
            tilt_axis: None,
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
        let circle = Circle::new(center, radius, self.axes()?);
        // The speed along a circle is r |theta'|.
        let law = phase_law(self.speed, self.ramp, phase, self.direction.sign() / radius)?;
        Ok((circle, law))
    }

    /// The in-plane axes: those of `plane`, or of the tilted plane when a tilt key is given
    /// (only with the horizontal plane, which the tilt turns).
    fn axes(&self) -> Result<(Vec3, Vec3), TrajectoryError> {
        if self.tilt.is_none() && self.tilt_axis.is_none() {
            return Ok(self.plane.axes());
        }
        if self.plane != Plane::Horizontal {
            let second = if self.tilt.is_some() { b::TILT.key } else { b::TILT_AXIS.key };
            return Err(TrajectoryError::Conflict {
                first: "trajectory.plane",
                second,
                hint: "a tilt turns the horizontal plane: leave `plane` out or make it \"horizontal\" \
                       (vertical_xz is tilt = pi/2 about tilt_axis = 0, vertical_yz is tilt = pi/2 \
                       about tilt_axis = pi/2)",
            });
        }
        let tilt = within(&b::TILT, self.tilt.unwrap_or(0.0))?;
        let azimuth = within(&b::TILT_AXIS, self.tilt_axis.unwrap_or(0.0))?;
        Ok(tilted_axes(tilt, azimuth))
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
    fn tilted_axes_are_orthonormal_with_u_horizontal_and_w_at_the_tilt() {
        for tilt in [0.0, 0.3, 1.0, std::f64::consts::FRAC_PI_2, 2.5, -0.7] {
            for azimuth in [0.0, 0.4, 2.0, -3.0] {
                let (u, w) = tilted_axes(tilt, azimuth);
                assert!((u.norm() - 1.0).abs() < 1e-15 && (w.norm() - 1.0).abs() < 1e-15);
                assert!(u.dot(&w).abs() < 1e-15);
                assert_eq!(u.z, 0.0);
                // The plane's normal makes the tilt angle with z_W.
                let cos_tilt = u.cross(&w).dot(&Vec3::z());
                assert!((cos_tilt - tilt.cos()).abs() < 1e-15, "tilt {tilt}, azimuth {azimuth}");
            }
        }
    }

    #[test]
    fn a_right_angle_tilt_about_x_or_y_is_the_vertical_plane() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        for (azimuth, plane) in [(0.0, Plane::VerticalXz), (half_pi, Plane::VerticalYz)] {
            let ((u, w), (u0, w0)) = (tilted_axes(half_pi, azimuth), plane.axes());
            assert!((u - u0).norm() < 1e-15 && (w - w0).norm() < 1e-15, "{plane:?}");
        }
        let ((u, w), (u0, w0)) = (tilted_axes(0.0, 0.0), Plane::Horizontal.axes());
        assert!((u - u0).norm() < 1e-15 && (w - w0).norm() < 1e-15);
    }

    #[test]
    fn spec_tilt_with_a_vertical_plane_is_refused_naming_both_keys() {
        for (text, key) in [
            ("plane = \"vertical_xz\"\ntilt = 0.5\n", "trajectory.tilt"),
            ("plane = \"vertical_yz\"\ntilt_axis = 0.5\n", "trajectory.tilt_axis"),
        ] {
            let message = match spec(text).build() {
                Ok(built) => panic!("should fail, built {built:?}"),
                Err(err) => err.to_string(),
            };
            assert!(message.contains("trajectory.plane") && message.contains(key), "{message}");
        }
        for (text, key) in [("tilt = nan\n", "trajectory.tilt"), ("tilt_axis = 1e9\n", "trajectory.tilt_axis")] {
            let err = spec(text).build().err().map(|e| e.to_string()).unwrap_or_default();
            assert!(err.contains(key), "{text}: {err}");
        }
    }

    #[test]
    fn spec_tilt_parses_and_tilts_the_plane() {
        let spec = spec("radius = 2.0\ntilt = 0.6\ntilt_axis = 0.2\n");
        assert_eq!((spec.tilt, spec.tilt_axis), (Some(0.6), Some(0.2)));
        let built = spec.build().map(|(circle, _)| (circle.u, circle.w));
        assert_eq!(built, Ok(tilted_axes(0.6, 0.2)));
    }

    #[test]
    fn circle_theta_derivatives_match_finite_differences() {
        let h = 1e-4;
        let tilted = [tilted_axes(0.6, 0.2), tilted_axes(2.0, -1.0)];
        let planes = [Plane::Horizontal, Plane::VerticalXz, Plane::VerticalYz].map(Plane::axes);
        for (plane, axes) in planes.into_iter().chain(tilted).enumerate() {
            let circle = Circle::new(Vec3::new(1.0, -2.0, 3.0), 1.7, axes);
            for k in 0..20 {
                let theta = -3.0 + 0.37 * f64::from(k);
                let jet = circle.jet(theta);
                let (plus, minus) = (circle.jet(theta + h), circle.jet(theta - h));
                for n in 0..4 {
                    let fd = (plus.0[n] - minus.0[n]) / (2.0 * h);
                    let err = (fd - jet.0[n + 1]).norm();
                    assert!(err < 1e-7, "plane {plane} order {} err {err}", n + 1);
                }
            }
        }
    }

    #[test]
    fn circle_point_lies_on_the_circle_at_phase_zero_along_u() {
        let circle = Circle::new(Vec3::new(0.0, 0.0, 2.0), 1.8, Plane::VerticalYz.axes());
        let p = circle.jet(0.0).0[0];
        assert!((p - Vec3::new(0.0, 1.8, 2.0)).norm() < 1e-15);
    }
}
