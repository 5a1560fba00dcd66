//! Effect (b), the motors, and what the four rotors exert at an instant.
//!
//! Each motor is first order, f' = (f_cmd - f) / tau_m, and the mixer's command is held over a
//! physics step (zero-order hold), so over the step the thrust is known in closed form:
//! f(s) = f_cmd + (f(0) - f_cmd) exp(-s / tau_m). The rigid body's RK4 stages sample it at
//! s = 0, dt/2 and dt instead of integrating it as part of the state (docs/plant.md,
//! Integration): exact instead of fourth order, and the rotor sums are formed three times a
//! step instead of four, the one at s = 0 being the last step's at s = dt.

use crate::frames::{GRAVITY, Vec3};
use crate::plant::lane::{Lane, Pair, V3};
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

    /// exp(-dt / (2 tau_m)) and exp(-dt / tau_m), cached: `Plant::advance` takes equal steps.
    #[inline]
    pub fn decay(&mut self, dt: f64) -> (f64, f64) {
        if dt != self.dt {
            self.dt = dt;
            self.decay = ((-0.5 * dt / self.tau).exp(), (-dt / self.tau).exp());
        }
        self.decay
    }
}

/// What the rotors exert at the start, the middle and the end of a physics step (the RK4
/// stages' times) under the held command `f_cmd`, from the thrusts `thrust`, which it leaves
/// at the step's end. With motor lag, `decay` is `Motors::decay` and `start` gives the
/// forces of the thrusts at the start; without it, the thrusts are `f_cmd` throughout.
#[inline(always)]
pub(crate) fn stages<T: Lane>(
    model: &RotorModel<T>,
    decay: Option<(T, T)>,
    thrust: &mut [T; 4],
    start: impl FnOnce(&[T; 4]) -> Stage<T>,
    f_cmd: &[T; 4],
) -> [Stage<T>; 3] {
    match decay {
        Some((half, full)) => {
            let f0 = *thrust;
            let at = |e: T| std::array::from_fn(|i| f_cmd[i] + (f0[i] - f_cmd[i]) * e);
            let (f_half, f_end) = (at(half), at(full));
            *thrust = f_end;
            [start(&f0), model.forces(&f_half), model.forces(&f_end)]
        }
        None => {
            *thrust = *f_cmd;
            [model.forces(f_cmd); 3]
        }
    }
}

/// What the rotors exert at one instant: their share of P (2) and P (4).
pub(crate) type RotorForces = Stage<f64>;

/// The constants that turn four rotor thrusts into `RotorForces`, in lanes (`lane`): one
/// plant's or two.
#[derive(Debug, Clone)]
pub(crate) struct RotorModel<T = f64> {
    mass: T,
    arm: (T, T),
    kappa: T,
    drag: V3<T>,
    drag_model: DragModel,
    sqrt_f_hover: T,
    /// J_r / sqrt(k_f): angular momentum per sqrt(N) of thrust, `None` without tau_g.
    gyro: Option<T>,
}

impl RotorModel {
    pub fn new(params: &PlantParams) -> Self {
        let v = &params.vehicle;
        Self {
            mass: v.mass,
            arm: (v.arm_x, v.arm_y),
            kappa: v.yaw_moment_ratio,
            drag: V3::of(&Vec3::from(params.drag)),
            drag_model: params.drag_model,
            sqrt_f_hover: (v.mass * GRAVITY / 4.0).sqrt(),
            gyro: params.gyroscopic.then(|| v.rotor_inertia / v.thrust_coefficient.sqrt()),
        }
    }
}

impl RotorModel<Pair> {
    /// Lane 0 `a`'s, lane 1 `b`'s; `None` unless both have the same drag model and both or
    /// neither the gyroscopic torque.
    pub fn pair(a: &RotorModel, b: &RotorModel) -> Option<Self> {
        let gyro = match (a.gyro, b.gyro) {
            (Some(ka), Some(kb)) => Some(Pair::new([ka, kb])),
            (None, None) => None,
            _ => return None,
        };
        let lanes = |x: f64, y: f64| Pair::new([x, y]);
        (a.drag_model == b.drag_model).then(|| Self {
            mass: lanes(a.mass, b.mass),
            arm: (lanes(a.arm.0, b.arm.0), lanes(a.arm.1, b.arm.1)),
            kappa: lanes(a.kappa, b.kappa),
            drag: V3::pair(a.drag, b.drag),
            drag_model: a.drag_model,
            sqrt_f_hover: lanes(a.sqrt_f_hover, b.sqrt_f_hover),
            gyro,
        })
    }
}

impl<T: Lane> RotorModel<T> {
    /// The forces of rotor thrusts `f` (N, in `Mixer`'s rotor order).
    #[inline(always)]
    pub fn forces(&self, f: &[T; 4]) -> Stage<T> {
        let (lx, ly) = self.arm;
        let zero = T::splat(0.0);
        let f = f.map(|fi| fi.max(zero));
        let (mut total, mut tau) = (zero, V3::new(zero, zero, zero));
        for i in 0..4 {
            total = total + f[i];
            tau.x = tau.x + T::splat(SIGN_Y[i]) * f[i];
            tau.y = tau.y - T::splat(SIGN_X[i]) * f[i];
            tau.z = tau.z + T::splat(SPIN[i]) * f[i];
        }
        let tau = V3::new(ly * tau.x, lx * tau.y, self.kappa * tau.z);
        // sqrt(f_i), proportional to the rotor speed Omega_i = sqrt(f_i / k_f), serves drag and gyro.
        let omega = f.map(T::sqrt);
        let drag = match self.drag_model {
            DragModel::Constant => self.drag,
            DragModel::RotorSpeed => {
                self.drag.scale(rotor_speed_drag_scale(omega[0] + omega[1] + omega[2] + omega[3], self.sqrt_f_hover))
            }
        };
        let spin = |i: usize| T::splat(-SPIN[i]) * omega[i];
        Stage {
            c: total / self.mass,
            tau,
            drag,
            h_z: self.gyro.map_or(zero, |k| k * (spin(0) + spin(1) + spin(2) + spin(3))),
        }
    }
}
