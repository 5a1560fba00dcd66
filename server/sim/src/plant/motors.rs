//! Effect (b), the motors, and what the four rotors exert at an instant.
//!
//! Each motor is first order, f' = (f_cmd - f) / tau_m, and the mixer's command is held over a
//! physics step (zero-order hold), so over the step the thrust is known in closed form:
//! f(s) = f_cmd + (f(0) - f_cmd) exp(-s / tau_m). The rigid body's RK4 stages sample it at
//! s = 0, dt/2 and dt instead of integrating it as part of the state (docs/plant.md,
//! Integration): exact instead of fourth order, and the rotor sums are formed three times a
//! step instead of four, the one at s = 0 being the last step's at s = dt.

use crate::frames::{GRAVITY, Vec3};
use crate::plant::lane::V3;
use crate::plant::mixer::{SIGN_X, SIGN_Y, SPIN};
use crate::plant::rigid_body::{Stage, rotor_speed_drag_scale};
use crate::plant::{DragModel, PlantParams};

/// The closed-form response of the four motors over one held command.
#[derive(Debug, Clone)]
pub(crate) struct Motors {
    /// tau_m, s; 0 for motors that follow their command at once.
    tau: f64,
    /// The step the decay factors below were computed for, s (NaN before the first).
    dt: f64,
    /// exp(-dt / (2 tau_m)) and exp(-dt / tau_m).
    decay: (f64, f64),
}

impl Motors {
    pub fn new(params: &PlantParams) -> Self {
        let tau = if params.motor_lag { params.vehicle.motor_time_constant } else { 0.0 };
        Self { tau, dt: f64::NAN, decay: (0.0, 0.0) }
    }

    /// Whether the thrust lags its command (otherwise it equals the command throughout).
    pub fn lag(&self) -> bool {
        self.tau > 0.0
    }

    /// The thrusts at the middle and the end of a step of `dt` from `f0` under `f_cmd`.
    /// The decay factors are cached: `Plant::advance` takes equal steps.
    #[inline]
    pub fn response(&mut self, f0: &[f64; 4], f_cmd: &[f64; 4], dt: f64) -> ([f64; 4], [f64; 4]) {
        if dt != self.dt {
            self.dt = dt;
            self.decay = ((-0.5 * dt / self.tau).exp(), (-dt / self.tau).exp());
        }
        let (half, full) = self.decay;
        let at = |e: f64| std::array::from_fn(|i| f_cmd[i] + (f0[i] - f_cmd[i]) * e);
        (at(half), at(full))
    }
}

/// What the rotors exert at one instant: their share of P (2) and P (4).
pub(crate) type RotorForces = Stage<f64>;

/// The constants that turn four rotor thrusts into `RotorForces`.
#[derive(Debug, Clone)]
pub(crate) struct RotorModel {
    mass: f64,
    arm: (f64, f64),
    kappa: f64,
    drag: Vec3,
    drag_model: DragModel,
    sqrt_f_hover: f64,
    /// J_r / sqrt(k_f): angular momentum per sqrt(N) of thrust, `None` without tau_g.
    gyro: Option<f64>,
}

impl RotorModel {
    pub fn new(params: &PlantParams) -> Self {
        let v = &params.vehicle;
        Self {
            mass: v.mass,
            arm: (v.arm_x, v.arm_y),
            kappa: v.yaw_moment_ratio,
            drag: Vec3::from(params.drag),
            drag_model: params.drag_model,
            sqrt_f_hover: (v.mass * GRAVITY / 4.0).sqrt(),
            gyro: params.gyroscopic.then(|| v.rotor_inertia / v.thrust_coefficient.sqrt()),
        }
    }

    /// The forces of rotor thrusts `f` (N, in `Mixer`'s rotor order).
    #[inline]
    pub fn forces(&self, f: &[f64; 4]) -> RotorForces {
        let (lx, ly) = self.arm;
        let f = f.map(|fi| fi.max(0.0));
        let mut total = 0.0;
        let mut tau = Vec3::zeros();
        for i in 0..4 {
            total += f[i];
            tau.x += SIGN_Y[i] * f[i];
            tau.y -= SIGN_X[i] * f[i];
            tau.z += SPIN[i] * f[i];
        }
        let tau = Vec3::new(ly * tau.x, lx * tau.y, self.kappa * tau.z);
        // sqrt(f_i), proportional to the rotor speed Omega_i = sqrt(f_i / k_f), serves drag and gyro.
        let omega = f.map(f64::sqrt);
        let drag = match self.drag_model {
            DragModel::Constant => self.drag,
            DragModel::RotorSpeed => rotor_speed_drag_scale(omega.iter().sum(), self.sqrt_f_hover) * self.drag,
        };
        let spin: f64 = (0..4).map(|i| -SPIN[i] * omega[i]).sum();
        RotorForces {
            c: total / self.mass,
            tau: V3::of(&tau),
            drag: V3::of(&drag),
            h_z: self.gyro.map_or(0.0, |k| k * spin),
        }
    }
}
