//! The plant's continuous state and its time derivative.

use nalgebra::{Quaternion, Vector4};

use crate::frames::{Quat, Vec3};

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

/// d/dt of `State`, with the quaternion as raw coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Derivative {
    pub p: Vec3,
    pub v: Vec3,
    pub q: Vector4<f64>,
    pub w: Vec3,
    pub rotor_thrust: [f64; 4],
}

/// The state as RK4 carries it between stages: the quaternion is not renormalised mid-step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RawState {
    pub p: Vec3,
    pub v: Vec3,
    pub q: Vector4<f64>,
    pub w: Vec3,
    pub rotor_thrust: [f64; 4],
}

impl RawState {
    pub fn from_state(s: &State) -> Self {
        Self { p: s.p, v: s.v, q: s.q.quaternion().coords, w: s.w, rotor_thrust: s.rotor_thrust }
    }

    pub fn into_state(self) -> State {
        State {
            p: self.p,
            v: self.v,
            q: Quat::new_normalize(Quaternion::from(self.q)),
            w: self.w,
            rotor_thrust: self.rotor_thrust,
        }
    }

    /// `self + h * d`.
    #[inline]
    pub fn add_scaled(&self, d: &Derivative, h: f64) -> Self {
        let mut f = self.rotor_thrust;
        for (fi, di) in f.iter_mut().zip(d.rotor_thrust) {
            *fi += h * di;
        }
        Self { p: self.p + h * d.p, v: self.v + h * d.v, q: self.q + h * d.q, w: self.w + h * d.w, rotor_thrust: f }
    }

    /// The attitude at this stage as a rotation matrix (normalising the raw quaternion).
    #[inline]
    pub fn rotation(&self) -> crate::frames::Mat3 {
        Quat::new_normalize(Quaternion::from(self.q)).to_rotation_matrix().into_inner()
    }
}
