//! The rigid-body dynamics with rotor drag, P (1)–(5).

use crate::control::RateCommand;
use crate::frames::{GRAVITY, Vec3};
use crate::plant::State;
use crate::plant::motors::RotorForces;
use crate::plant::rate_loop::ideal_torque;
use crate::plant::state::{Derivative, RawState};

/// What drives the body during one physics step besides its state and the actuation.
pub(crate) struct Inputs<'a> {
    /// Principal moments of inertia (J is diagonal in the body frame).
    pub inertia: &'a Vec3,
    pub kh: f64,
    /// The A and B torque terms of P (4), `None` when both are zero (every shipped plant).
    pub torque_ab: Option<(&'a Vec3, &'a Vec3)>,
    pub wind: Vec3,
}

/// The actuation at one RK4 stage: thrust and torque directly (ideal, with the continuous
/// rate loop acting on the stage's rates), or what the rotors exert at the stage's time.
#[derive(Clone, Copy)]
pub(crate) enum Drive<'a> {
    Ideal { cmd: &'a RateCommand, kp: &'a Vec3, drag: &'a Vec3 },
    Rotors(&'a RotorForces),
}

/// One RK4 step of `dt` of the rigid body from `state`, the actuation being `drives` at the
/// step's start, middle and end. The rotor thrusts are left to the caller (`motors`).
#[inline]
pub(crate) fn step(state: &mut State, dt: f64, u: &Inputs<'_>, drives: [Drive<'_>; 3]) {
    let [start, middle, end] = drives;
    let x0 = RawState::from_state(state);
    let k1 = derivative(&x0, u, start);
    let x2 = x0.add_scaled(&k1, 0.5 * dt);
    let k2 = derivative(&x2, u, middle);
    let x3 = x0.add_scaled(&k2, 0.5 * dt);
    let k3 = derivative(&x3, u, middle);
    let x4 = x0.add_scaled(&k3, dt);
    let k4 = derivative(&x4, u, end);
    // x1 = x0 + dt/6 (k1 + 2 k2 + 2 k3 + k4); P (1), p' = v, with the stages' velocities.
    let x1 = x0.add_scaled(&k1.add(&k4).add_scaled(&k2.add(&k3), 2.0), dt / 6.0);
    state.p += (dt / 6.0) * (x0.v + x4.v + 2.0 * (x2.v + x3.v));
    state.v = x1.v;
    state.q = x1.attitude();
    state.w = x1.w;
}

/// The factor on D of `DragModel::RotorSpeed`: the mean of Omega_i / Omega_hover over the
/// rotors, from the sum of sqrt(f_i) (rotor speed is proportional to sqrt(thrust)).
#[inline]
pub(crate) fn rotor_speed_drag_scale(sqrt_thrust_sum: f64, sqrt_f_hover: f64) -> f64 {
    sqrt_thrust_sum / (4.0 * sqrt_f_hover)
}

/// The rotor-drag acceleration -R D R^T v_air of P (2), with D scaled by `scale`.
#[inline]
pub(crate) fn drag_acceleration(r: &crate::frames::Mat3, v_air_body: &Vec3, drag: &Vec3, scale: f64) -> Vec3 {
    -(r * (scale * drag.component_mul(v_air_body)))
}

/// d/dt of (v, q, w), P (2)–(4) with the thrust model (5); p' = v (P (1)) is the
/// integrator's.
#[inline(always)]
pub(crate) fn derivative(x: &RawState, u: &Inputs<'_>, drive: Drive<'_>) -> Derivative {
    let r = x.rotation();
    let v_air = x.v - u.wind;
    let v_air_body = r.transpose() * v_air;
    // v_h = v_air . (x_B + y_B), P (5), read in body coordinates.
    let v_h = v_air_body.x + v_air_body.y;
    let (c, torque, drag, h_z) = match drive {
        Drive::Ideal { cmd, kp, drag } => (cmd.c_cmd, ideal_torque(cmd, kp, &x.w, u.inertia), *drag, 0.0),
        Drive::Rotors(f) => (f.c, f.tau, f.drag, f.h_z),
    };
    let c = c + u.kh * v_h * v_h; // P (5)

    // P (2): v' = c z_B - R D R^T v_air - g z_W, as R (c e_z - D R^T v_air) - g z_W.
    let drag_body = drag.component_mul(&v_air_body);
    let mut v_dot = r * Vec3::new(-drag_body.x, -drag_body.y, c - drag_body.z);
    v_dot.z -= GRAVITY;
    // P (3) as q' = q (0, w / 2), with the quaternion's coordinates (x, y, z, w).
    let half_w = 0.5 * x.w;
    let q_v = Vec3::new(x.q.x, x.q.y, x.q.z);
    let q_v_dot = x.q.w * half_w + q_v.cross(&half_w);
    let q_dot = nalgebra::Vector4::new(q_v_dot.x, q_v_dot.y, q_v_dot.z, -q_v.dot(&half_w));
    // P (4): J w' = tau - w x J w - tau_g - A R^T v_air - B w, with tau_g = w x (0, 0, h_z)
    // folded into the first cross product.
    let mut angular_momentum = u.inertia.component_mul(&x.w);
    angular_momentum.z += h_z;
    let mut moment = torque - x.w.cross(&angular_momentum);
    if let Some((a, b)) = u.torque_ab {
        moment -= a.component_mul(&v_air_body);
        moment -= b.component_mul(&x.w);
    }
    Derivative { v: v_dot, q: q_dot, w: moment.component_div(u.inertia) }
}
