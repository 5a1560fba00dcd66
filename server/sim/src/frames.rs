//! Frames, units and the small linear-algebra vocabulary shared by every module.
//!
//! Conventions (P §II, TR §1.1):
//! - World frame `W`: z up, gravity `g` along `-z_W`.
//! - Body frame `B`: x forward, y left, z up along the thrust axis; origin at the centre of mass.
//! - `R = [x_B y_B z_B]` maps body coordinates to world coordinates (`world_from_body`).
//! - Body rates `w` are expressed in body coordinates.
//! - SI units everywhere: metres, seconds, radians, kilograms, newtons.
//!   "Mass-normalised" thrusts are accelerations in m/s^2.

/// A 3-vector of `f64`.
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3x3 matrix of `f64`.
pub type Mat3 = nalgebra::Matrix3<f64>;
/// A unit quaternion, always `world_from_body` when it holds an attitude.
pub type Quat = nalgebra::UnitQuaternion<f64>;

/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = 9.81;

/// `z_W`, the world's up axis.
#[inline]
pub fn z_world() -> Vec3 {
    Vec3::z()
}

/// The skew-symmetric matrix `[w]x` with `[w]x b = w x b` (TR (1)).
#[inline]
pub fn skew(w: &Vec3) -> Mat3 {
    Mat3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// A rotation matrix from its three columns, re-orthonormalised into a unit quaternion.
#[inline]
pub fn quat_from_axes(x_b: &Vec3, y_b: &Vec3, z_b: &Vec3) -> Quat {
    let r = Mat3::from_columns(&[*x_b, *y_b, *z_b]);
    Quat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r))
}

/// Normalises `v`, or returns `None` when its norm is below `eps`.
#[inline]
pub(crate) fn try_normalize(v: &Vec3, eps: f64) -> Option<Vec3> {
    let n = v.norm();
    (n > eps).then(|| v / n)
}
