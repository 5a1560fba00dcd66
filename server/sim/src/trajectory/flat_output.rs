//! The flat outputs of the quadrotor and their derivatives (P §IV): position and heading.

use crate::frames::Vec3;

/// Position up to snap and heading up to its second derivative, at one instant, in the world
/// frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlatOutput {
    /// Position p, m.
    pub p: Vec3,
    /// Velocity v, m/s.
    pub v: Vec3,
    /// Acceleration a, m/s^2.
    pub a: Vec3,
    /// Jerk j, m/s^3.
    pub j: Vec3,
    /// Snap s, m/s^4.
    pub s: Vec3,
    /// Heading psi, rad (P (9)).
    pub psi: f64,
    /// Heading rate, rad/s.
    pub psi_dot: f64,
    /// Heading acceleration, rad/s^2.
    pub psi_ddot: f64,
}
