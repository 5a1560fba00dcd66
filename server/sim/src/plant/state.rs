//! The plant's continuous state and its time derivative.

use nalgebra::{Quaternion, Vector4};

use crate::frames::{Mat3, Quat, Vec3};

/// True state of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Position, world, m.
    pub p: Vec3,
    /// Velocity, world, m/s.
    pub v: Vec3,
    /// Attitude, world from body; renormalised after every step so it stays on SO(3).
    pub q: Quat,
    /// Body rates, body frame, rad/s.
    pub w: Vec3,
    /// Rotor thrusts, N (see `Mixer` for the rotor order).
    pub rotor_thrust: [f64; 4],
}

impl State {
    /// At rest at `p`, level, with the rotors holding `hover_thrust` each.
    pub fn at_rest(p: Vec3, hover_thrust: f64) -> Self {
        Self { p, v: Vec3::zeros(), q: Quat::identity(), w: Vec3::zeros(), rotor_thrust: [hover_thrust; 4] }
    }
}

/// d/dt of `RawState`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Derivative {
    pub v: Vec3,
    pub q: Vector4<f64>,
    pub w: Vec3,
}

impl Derivative {
    /// `self + d`.
    #[inline]
    pub fn add(&self, d: &Derivative) -> Self {
        Self { v: self.v + d.v, q: self.q + d.q, w: self.w + d.w }
    }

    /// `self + h * d`.
    #[inline]
    pub fn add_scaled(&self, d: &Derivative, h: f64) -> Self {
        Self { v: self.v + h * d.v, q: self.q + h * d.q, w: self.w + h * d.w }
    }
}

/// The part of the state RK4 carries between stages: the quaternion as raw coordinates
/// (x, y, z, w), not renormalised mid-step. The position enters no derivative, and the rotor
/// thrusts are known in closed form (`motors`), so neither is a stage variable.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RawState {
    pub v: Vec3,
    pub q: Vector4<f64>,
    pub w: Vec3,
}

impl RawState {
    pub fn from_state(s: &State) -> Self {
        Self { v: s.v, q: s.q.quaternion().coords, w: s.w }
    }

    /// The unit quaternion of `q`.
    pub fn attitude(&self) -> Quat {
        Quat::new_normalize(Quaternion::from(self.q))
    }

    /// `self + h * d`.
    #[inline]
    pub fn add_scaled(&self, d: &Derivative, h: f64) -> Self {
        Self { v: self.v + h * d.v, q: self.q + h * d.q, w: self.w + h * d.w }
    }

    /// The attitude at this stage as a rotation matrix: that of the normalised quaternion,
    /// formed from the raw one with 2 / |q|^2 in place of the unit quaternion's 2, which
    /// spares the square root and the four divisions of normalising first.
    #[inline]
    pub fn rotation(&self) -> Mat3 {
        let (x, y, z, w) = (self.q.x, self.q.y, self.q.z, self.q.w);
        let s = 2.0 / (x * x + y * y + z * z + w * w);
        let (xs, ys, zs) = (x * s, y * s, z * s);
        let (wx, wy, wz) = (w * xs, w * ys, w * zs);
        let (xx, xy, xz) = (x * xs, x * ys, x * zs);
        let (yy, yz, zz) = (y * ys, y * zs, z * zs);
        Mat3::new(
            1.0 - (yy + zz),
            xy - wz,
            xz + wy,
            xy + wz,
            1.0 - (xx + zz),
            yz - wx,
            xz - wy,
            yz + wx,
            1.0 - (xx + yy),
        )
    }
}
