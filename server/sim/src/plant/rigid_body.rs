//! The rigid-body dynamics with rotor drag, P (1)–(5).

use nalgebra::{Quaternion, Vector4};

use crate::control::RateCommand;
use crate::frames::{GRAVITY, Vec3, z_world};
use crate::plant::DragModel;
use crate::plant::mixer::{SIGN_X, SIGN_Y, SPIN};
use crate::plant::rate_loop::ideal_torque;
use crate::plant::state::{Derivative, RawState};

/// What drives the body during one physics step besides its state.
pub(crate) struct Inputs<'a> {
    /// Principal moments of inertia (J is diagonal in the body frame).
    pub inertia: &'a Vec3,
    pub drag: &'a Vec3,
    pub kh: f64,
    pub drag_model: DragModel,
    pub a: &'a Vec3,
    pub b: &'a Vec3,
    pub wind: Vec3,
    pub mass: f64,
    pub actuation: Actuation,
}

/// The actuation during a step: either thrust and torque directly (ideal), or rotor thrust
/// commands with first-order motors.
pub(crate) enum Actuation {
    Ideal {
        cmd: RateCommand,
        kp: Vec3,
    },
    /// `gyro` holds (k_f, J_r) when the gyroscopic torque is on.
    Rotors {
        f_cmd: [f64; 4],
        motor_tau: f64,
        arm: (f64, f64),
        kappa: f64,
        sqrt_f_hover: f64,
        gyro: Option<(f64, f64)>,
    },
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

/// d/dt of the state, P (1)–(4) with the thrust model (5).
#[inline]
pub(crate) fn derivative(x: &RawState, u: &Inputs<'_>) -> Derivative {
    let r = x.rotation();
    let x_b = r.column(0);
    let y_b = r.column(1);
    let z_b = r.column(2);
    let v_air = x.v - u.wind;
    let v_air_body = r.transpose() * v_air;
    let v_h = v_air.dot(&(x_b + y_b));

    let (c, torque, drag_scale, f_dot, tau_g) = match &u.actuation {
        Actuation::Ideal { cmd, kp } => {
            (cmd.c_cmd, ideal_torque(cmd, kp, &x.w, u.inertia), 1.0, [0.0; 4], Vec3::zeros())
        }
        Actuation::Rotors { f_cmd, motor_tau, arm: (lx, ly), kappa, sqrt_f_hover, gyro } => {
            let f = &x.rotor_thrust;
            let mut total = 0.0;
            let mut tau = Vec3::zeros();
            let mut sqrt_sum = 0.0;
            let mut signed_sqrt_sum = 0.0;
            let mut f_dot = [0.0; 4];
            for i in 0..4 {
                let fi = f[i].max(0.0);
                total += fi;
                tau.x += SIGN_Y[i] * ly * fi;
                tau.y -= SIGN_X[i] * lx * fi;
                tau.z += SPIN[i] * kappa * fi;
                // Rotor speed Omega_i = sqrt(f_i / k_f): one square root serves drag and gyro.
                let sqrt_f = fi.sqrt();
                sqrt_sum += sqrt_f;
                signed_sqrt_sum -= SPIN[i] * sqrt_f;
                if *motor_tau > 0.0 {
                    f_dot[i] = (f_cmd[i] - f[i]) / motor_tau;
                }
            }
            // tau_g = w x (sum of rotor angular momenta J_r Omega_i along z_B), P (4).
            let tau_g = gyro.map_or(Vec3::zeros(), |(k_f, j_r)| {
                x.w.cross(&Vec3::new(0.0, 0.0, j_r * signed_sqrt_sum / k_f.sqrt()))
            });
            let scale = match u.drag_model {
                DragModel::Constant => 1.0,
                DragModel::RotorSpeed => rotor_speed_drag_scale(sqrt_sum, *sqrt_f_hover),
            };
            (total / u.mass, tau, scale, f_dot, tau_g)
        }
    };
    let c = c + u.kh * v_h * v_h; // P (5)

    // P (2): v' = -g z_W + c z_B - R D R^T v, with the airspeed.
    let v_dot = -GRAVITY * z_world() + c * z_b + drag_acceleration(&r, &v_air_body, u.drag, drag_scale);
    // P (3) as q' = q (0, w) / 2.
    let q = Quaternion::from(x.q);
    let q_dot = (q * Quaternion::from_parts(0.0, x.w)).coords * 0.5;
    // P (4).
    let w_dot = (torque
        - x.w.cross(&u.inertia.component_mul(&x.w))
        - tau_g
        - u.a.component_mul(&v_air_body)
        - u.b.component_mul(&x.w))
    .component_div(u.inertia);
    Derivative { p: x.v, v: v_dot, q: Vector4::from(q_dot), w: w_dot, rotor_thrust: f_dot }
}
