//! The plant's continuous state; what RK4 carries of it is `rigid_body::Body`.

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
