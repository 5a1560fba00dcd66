//! The paper's cascaded controller: flatness feed-forward plus position and attitude feedback,
//! P §V. Outputs a collective thrust and body rates for a low-level rate loop.

mod attitude;
mod drag_coefficients;
mod flatness;
mod gains;
mod integral;
mod position;
mod predictor;

pub use drag_coefficients::DragCoefficients;
pub use flatness::{HEADING_BAND, ReferenceInputs, reference_inputs};
pub use gains::Gains;
pub use predictor::{Predictor, RATE_TIME_CONSTANT, THRUST_TIME_CONSTANT};

use serde::{Deserialize, Serialize};

use crate::frames::{Quat, Vec3, skew};
use crate::trajectory::FlatOutput;

/// What the high-level controller sends to the rate loop: `[c_cmd, w_des]` plus the angular
/// acceleration feed-forward, P (36)–(38).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RateCommand {
    /// Mass-normalised collective thrust command c_cmd, m/s^2.
    pub c_cmd: f64,
    /// Desired body rates w_des, body frame, rad/s.
    pub w_des: Vec3,
    /// Desired angular accelerations dw_des/dt, body frame, rad/s^2.
    pub w_dot_des: Vec3,
}

impl RateCommand {
    /// Whether every component is a finite number.
    pub fn is_finite(&self) -> bool {
        self.c_cmd.is_finite()
            && self.w_des.iter().all(|x| x.is_finite())
            && self.w_dot_des.iter().all(|x| x.is_finite())
    }
}

/// The state estimate the controller sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Position, world, m.
    pub p: Vec3,
    /// Velocity, world, m/s.
    pub v: Vec3,
    /// Attitude, world from body.
    pub q: Quat,
    /// Body rates, body frame, rad/s.
    pub w: Vec3,
}

/// Everything one controller evaluation produced, for logging and observations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// The command for the rate loop.
    pub command: RateCommand,
    /// The feed-forward reference inputs.
    pub reference: ReferenceInputs,
    /// Desired attitude, P (33)–(35).
    pub q_des: Quat,
    /// Desired acceleration including gravity, P (31), m/s^2.
    pub a_des: Vec3,
}

/// Controller configuration: which drag model it assumes and its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerParams {
    /// The drag the controller compensates: `DragCoefficients::NONE` for the drag-unaware
    /// variant.
    pub drag: DragCoefficients,
    /// Feedback gains.
    pub gains: Gains,
    /// Sample the rate feed-forward in the middle of the control period the command is held
    /// over, instead of at its start. The paper does not say; on by default because the
    /// start-sampled feed-forward lags by half a period (a first-order error that open-loop
    /// flight integrates: 0.2 m over 10 s at 1 kHz, against 0.1 mm at the midpoint).
    pub rate_feedforward_midpoint: bool,
    /// The vehicle mass the controller believes, kg: its mass-normalised thrust command
    /// becomes rotor thrust as `mass * c_cmd` on board. `None` is the plant's nominal mass (the
    /// scenario's, before randomisation), so a randomised or mistyped mass is a real mismatch.
    pub mass: Option<f64>,
    /// Latency the controller compensates by forward prediction, s (`control/predictor.rs`):
    /// it flies the estimate predicted this far ahead against the reference as far ahead.
    /// The paper: 0.032 (P §VII-A). 0: none.
    pub latency_compensation: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            drag: DragCoefficients::NONE,
            gains: Gains::default(),
            rate_feedforward_midpoint: true,
            mass: None,
            latency_compensation: 0.0,
        }
    }
}

/// The flatness-based controller of P §V.
#[derive(Debug, Clone)]
pub struct Controller {
    params: ControllerParams,
    /// The position loop's integral state; stays zero unless the gains have an integral term.
    integral: integral::PositionIntegral,
}

impl Controller {
    /// A controller with the given drag model and gains.
    pub fn new(params: ControllerParams) -> Self {
        Self { params, integral: integral::PositionIntegral::default() }
    }

    /// Its parameters.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// Integrates one control period `dt` of the position error of `est` against `flat` into
    /// the integral term (`control/integral.rs`); nothing when the gains have none. Call it
    /// once per control step, before that step's `compute`.
    pub fn advance_integral(&mut self, flat: &FlatOutput, est: &Estimate, dt: f64) {
        if self.params.gains.has_integral() {
            self.integral.advance(&self.params.gains, &(flat.p - est.p), dt);
        }
    }

    /// Empties the integral term (at the start of a flight).
    pub fn reset_integral(&mut self) {
        self.integral = integral::PositionIntegral::default();
    }

    /// The integral term's acceleration a_i, world, m/s^2 (zero without one).
    pub fn integral_acceleration(&self) -> Vec3 {
        self.integral.acceleration()
    }

    /// One evaluation of the control law for the reference `flat` and the estimate `est`.
    pub fn compute(&self, flat: &FlatOutput, est: &Estimate) -> ControlOutput {
        self.compute_split(flat, flat, est)
    }

    /// As `compute`, but the rate feed-forward (w_ref, w'_ref and the R_ref that rotates them)
    /// comes from `flat_rates`. A command held over a control period is best matched by the
    /// reference in the middle of that period: sampling the rates there turns the hold's
    /// first-order lag into a second-order error (see `ControllerParams`).
    pub fn compute_split(&self, flat: &FlatOutput, flat_rates: &FlatOutput, est: &Estimate) -> ControlOutput {
        let ControllerParams { drag, gains, .. } = &self.params;
        let r_est = est.q.to_rotation_matrix().into_inner();
        let x_b_est = r_est.column(0).into_owned();
        let z_b_est = r_est.column(2).into_owned();

        let reference = reference_inputs(flat, drag, &x_b_est, &z_b_est);
        let r_ref = reference.world_from_body;

        let mut a_fb = position::feedback_acceleration(gains, &(flat.p - est.p), &(flat.v - est.v));
        if gains.has_integral() {
            // PID position loop: a_fb += a_i (`control/integral.rs`). Skipped when off, so that the
            // paper's PD controller stays bit for bit.
            a_fb += self.integral.acceleration();
        }
        let a_des = position::desired_acceleration(&a_fb, &flat.a, &r_ref, &drag.matrix(), &flat.v);
        let q_des = position::desired_attitude(&a_des, flat.psi, &x_b_est, &z_b_est);
        let c_cmd = position::collective_command(&a_des, &r_est, &est.v, drag.kh, gains.min_collective);

        // Reference rates live in the reference body frame; rotate them into the estimated one
        // (docs/reference-choices.md, Rotating the rate feed-forward):
        // w_des = R^T R_ref w_ref + w_fb, P (37);
        // w'_des = R^T R_ref w'_ref - [w]x R^T R_ref w_ref, P (38).
        let rates = if flat_rates == flat { reference } else { reference_inputs(flat_rates, drag, &x_b_est, &z_b_est) };
        let est_from_ref = r_est.transpose() * rates.world_from_body;
        let w_ref = est_from_ref * rates.w_body;
        let w_fb = attitude::feedback_rates(gains, &est.q, &q_des);
        let w_dot_des = est_from_ref * rates.w_dot_body - skew(&est.w) * w_ref;

        ControlOutput { command: RateCommand { c_cmd, w_des: w_ref + w_fb, w_dot_des }, reference, q_des, a_des }
    }
}
