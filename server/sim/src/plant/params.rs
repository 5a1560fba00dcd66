//! Plant parameters: the paper's model plus each effect the controller does not know about.
//! `docs/plant.md` sets each one against what the controller assumes.

use serde::{Deserialize, Serialize};

use crate::scenario::Invalid;
use crate::scenario::bounds as b;
use crate::vehicle::VehicleParams;

/// How the rotor-drag matrix depends on the rotors' state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DragModel {
    /// Constant D, as in the paper's model, P (2).
    Constant,
    /// Effect (a): drag proportional to rotor speed, i.e. to sqrt(thrust) (Kai et al. 2017;
    /// docs/reference-choices.md, Drag that grows with thrust). D is the value at hover; each
    /// rotor contributes a quarter of it scaled by Omega_i / Omega_hover = sqrt(f_i / f_hover).
    RotorSpeed,
}

/// How the rate command becomes a torque and a thrust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuation {
    /// The controller's own model: c = c_cmd + k_h v_h^2 exactly, and a continuous rate loop
    /// whose torque is applied as commanded.
    Ideal,
    /// Effects (b) and (c): a discrete body-rate loop at `rate_loop.rate_hz`, a prioritising
    /// mixer, per-rotor thrust limits, first-order motors and rotor yaw moments.
    Rotors,
}

/// Body-rate loop on the flight controller (docs/reference-choices.md, Rate loop):
/// tau = J (K_p (w_des - w) + K_d (w'_des - w') + w'_des) + w x J w.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RateLoopParams {
    /// Loop rate, Hz; also the physics step. Default 1000; the paper's flight controller ran
    /// at 4000.
    pub rate_hz: f64,
    /// Proportional gains (roll, pitch, yaw), 1/s.
    pub kp: [f64; 3],
    /// Derivative gains (roll, pitch, yaw), dimensionless.
    pub kd: [f64; 3],
}

impl Default for RateLoopParams {
    fn default() -> Self {
        Self { rate_hz: 1000.0, kp: [30.0, 30.0, 10.0], kd: [0.3, 0.3, 0.0] }
    }
}

impl RateLoopParams {
    /// Checks the rate and the gains against their ranges (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::RATE_LOOP_HZ.check(self.rate_hz)?;
        b::RATE_LOOP_KP.check_each(&self.kp)?;
        b::RATE_LOOP_KD.check_each(&self.kd)?;
        Ok(())
    }
}

/// Effect (e): zero-mean Gaussian noise on the state estimate the controller sees.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseParams {
    /// Position standard deviation, m.
    pub position: f64,
    /// Velocity standard deviation, m/s.
    pub velocity: f64,
    /// Attitude standard deviation, rad (a small rotation about a random axis).
    pub attitude: f64,
    /// Body-rate standard deviation, rad/s.
    pub rate: f64,
}

impl NoiseParams {
    /// Checks each standard deviation against its range (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::NOISE_POSITION.check(self.position)?;
        b::NOISE_VELOCITY.check(self.velocity)?;
        b::NOISE_ATTITUDE.check(self.attitude)?;
        b::NOISE_RATE.check(self.rate)?;
        Ok(())
    }
}

/// Effect (f): wind, constant plus gusts; it acts through the airspeed in the drag terms.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindParams {
    /// Mean wind velocity, world, m/s.
    pub mean: [f64; 3],
    /// Gust standard deviation per axis, m/s (stationary Ornstein–Uhlenbeck process).
    pub gust_std: [f64; 3],
    /// Gust correlation time, s. Default 0 means no gusts whatever `gust_std` says.
    pub gust_time_constant: f64,
}

impl WindParams {
    /// Checks the mean, the gusts and their time constant against their ranges
    /// (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::WIND_MEAN.check_each(&self.mean)?;
        b::WIND_GUST_STD.check_each(&self.gust_std)?;
        b::WIND_GUST_TIME_CONSTANT.check(self.gust_time_constant)?;
        Ok(())
    }
}

/// Effect (g): a state estimate sampled at a fixed rate and delivered after a delay, as a
/// motion-capture system gives it (`plant/sampled_estimate.rs`). Both 0: continuous and
/// immediate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateParams {
    /// Sample rate, Hz; 0 samples every physics step. The paper's OptiTrack: 200.
    pub rate_hz: f64,
    /// Delay from a sample to the controller, s.
    pub delay: f64,
}

impl EstimateParams {
    /// Checks the rate and the delay against their ranges (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::ESTIMATE_RATE_HZ.check(self.rate_hz)?;
        b::ESTIMATE_DELAY.check(self.delay)?;
        Ok(())
    }
}

/// The paper preset's delay from a motion-capture sample to the controller, s: OptiTrack's own
/// latency at 200 Hz, of the order of one frame (`docs/plant.md#the-paper-preset`).
pub const PAPER_ESTIMATE_DELAY: f64 = 0.005;
/// The paper preset's command latency, s: what makes the mean total latency the 32 ms the
/// paper compensates (P §VII-A), with the estimate's 5 ms delay and its mean age of half a
/// 200 Hz frame, 2.5 ms (`docs/plant.md#the-paper-preset`).
pub const PAPER_COMMAND_LATENCY: f64 = 0.0245;
/// The paper preset's constant thrust error (effect (h)): fitted on the circle rows of P
/// Table I, at the bound of 1.5 % the fit was given (`docs/plant.md#the-paper-preset`).
pub const PAPER_THRUST_ERROR: f64 = 0.015;
/// The paper preset's split of the drag identified on the circle at 4 m/s, (0.544, 0.386)
/// 1/s, into the linear rotor drag (effect (a), given at hover) and the quadratic airframe
/// drag (effect (l)): a share of 0.2 along x_B and 0.8 along y_B is quadratic, set from the
/// paper's identification on the circle at 2.8 m/s (`docs/plant.md#the-paper-preset`).
pub const PAPER_QUADRATIC_SHARE: [f64; 2] = [0.2, 0.8];

/// Everything that defines the simulated vehicle and its surroundings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantParams {
    /// Mass, inertia, rotors.
    pub vehicle: VehicleParams,
    /// True rotor-drag coefficients (d_x, d_y, d_z), 1/s, P (2). With
    /// `DragModel::RotorSpeed` these are the values at hover.
    pub drag: [f64; 3],
    /// True k_h of the thrust model c = c_cmd + k_h v_h^2, 1/m, P (5). v_h = v^T (x_B + y_B)
    /// with the airspeed, as in the paper (not the world horizontal speed of its public code).
    pub kh: f64,
    /// Constant or rotor-speed-dependent drag.
    pub drag_model: DragModel,
    /// Diagonal of A in P (4): torque from the body-frame airspeed, N s.
    pub torque_drag_a: [f64; 3],
    /// Diagonal of B in P (4): torque from the body rates, N m s.
    pub torque_drag_b: [f64; 3],
    /// Ideal or per-rotor actuation.
    pub actuation: Actuation,
    /// First-order motor dynamics with the vehicle's time constant; off means thrusts follow
    /// their commands at once. Only with `Actuation::Rotors`.
    pub motor_lag: bool,
    /// Gyroscopic torque of the rotors, tau_g in P (4). Only with `Actuation::Rotors`.
    pub gyroscopic: bool,
    /// The rate loop; its rate is also the physics step.
    pub rate_loop: RateLoopParams,
    /// Effect (d): delay between a command and its effect, s.
    pub latency: f64,
    /// Effect (e).
    pub noise: NoiseParams,
    /// Effect (f).
    pub wind: WindParams,
    /// Effect (g): when the estimate is sampled and how late it arrives.
    pub estimate: EstimateParams,
    /// Effect (h): relative error of the thrust the rotors produce against the thrust the
    /// mixer asks for, e.g. a battery-voltage compensation that is off (P §VII-A compensates
    /// the thrust commands for the battery voltage). 0.02: 2 % more thrust. Only with
    /// `Actuation::Rotors`.
    pub thrust_error: f64,
    /// Effect (j), battery sag: the thrust error's drift, 1/s; the rotors give
    /// (1 + thrust_error + thrust_error_rate t) times what the mixer asks for at time t
    /// (`plant/rotor_gains.rs`). Only with `Actuation::Rotors`.
    pub thrust_error_rate: f64,
    /// Effect (k), rotor spread: each rotor's own relative thrust error, in `Mixer`'s rotor
    /// order (front-left, rear-left, rear-right, front-right). Only with `Actuation::Rotors`.
    pub rotor_thrust_spread: [f64; 4],
    /// Effect (j), battery ripple: standard deviation of a common thrust error that fluctuates
    /// about the drift (stationary Ornstein–Uhlenbeck). Only with `Actuation::Rotors`.
    pub thrust_error_std: f64,
    /// Its correlation time, s; 0 turns the ripple off whatever `thrust_error_std` says (as
    /// `WindParams::gust_time_constant` does the gusts).
    pub thrust_error_time_constant: f64,
    /// Effect (l): drag quadratic in the airspeed, a = -R K |v_air| R^T v_air, the diagonal of
    /// K, mass-normalised, 1/m (`plant/airframe_drag.rs`).
    pub drag_quadratic: [f64; 3],
}

impl PlantParams {
    /// The controller's model exactly: constant drag, no extra effects, torque as commanded.
    /// `drag` and `kh` are the paper's circle-identified values.
    pub fn ideal() -> Self {
        Self {
            vehicle: VehicleParams::racer(),
            drag: [0.544, 0.386, 0.0],
            kh: 0.009,
            drag_model: DragModel::Constant,
            torque_drag_a: [0.0; 3],
            torque_drag_b: [0.0; 3],
            actuation: Actuation::Ideal,
            motor_lag: false,
            gyroscopic: false,
            rate_loop: RateLoopParams::default(),
            latency: 0.0,
            noise: NoiseParams::default(),
            wind: WindParams::default(),
            estimate: EstimateParams::default(),
            thrust_error: 0.0,
            thrust_error_rate: 0.0,
            rotor_thrust_spread: [0.0; 4],
            thrust_error_std: 0.0,
            thrust_error_time_constant: 0.0,
            drag_quadratic: [0.0; 3],
        }
    }

    /// What the paper's model leaves out: drag growing with rotor speed, rotors with motor lag
    /// and limits, a discrete rate loop and a saturating mixer. The hover drag is chosen so
    /// that at the circle's thrust (13.24 m/s^2, factor sqrt(13.24/9.81) = 1.16) it matches the
    /// paper's circle-identified (0.544, 0.386). Latency, noise and wind stay off.
    pub fn realistic() -> Self {
        Self {
            drag: [0.468, 0.332, 0.0],
            drag_model: DragModel::RotorSpeed,
            actuation: Actuation::Rotors,
            motor_lag: true,
            gyroscopic: true,
            ..Self::ideal()
        }
    }

    /// The same vehicle carrying `k` times its mass (a payload, a heavier battery). Rotors and
    /// air are unchanged: the rotor thrust limits in newtons stay, and the drag forces too, so
    /// the mass-normalised D of P (2) and k_h of P (5) shrink by k. Rotor-speed drag is given at
    /// hover, where the heavier vehicle's rotors turn sqrt(k) times faster (f = k_f Omega^2),
    /// so its D shrinks by sqrt(k) only. The inertia is kept.
    pub fn scale_mass(&mut self, k: f64) {
        self.vehicle.mass *= k;
        self.vehicle.thrust_to_weight /= k;
        let drag = match self.drag_model {
            DragModel::Constant => 1.0 / k,
            DragModel::RotorSpeed => 1.0 / k.sqrt(),
        };
        self.drag.iter_mut().for_each(|d| *d *= drag);
        self.kh /= k;
    }

    /// The error sources of the paper's real flights (P §VII-A), each from its source or
    /// fitted to the circle rows of P Table I (`docs/plant.md#the-paper-preset`): the
    /// realistic plant, plus
    /// - the flight controller's rate loop at 4 kHz (P §VII-A);
    /// - motion capture at 200 Hz (P §VII-A) with its noise and delay (effects (e), (g));
    /// - the pipeline latency of the commands (effect (d)), which with the estimate's delay
    ///   and age makes the 32 ms the controller compensates on average (P §VII-A,
    ///   `[controller] latency_compensation`);
    /// - the drag split into a linear and a quadratic part (effects (a), (l)), so that it grows
    ///   with the speed as the paper's identifications at 2.8 and 4 m/s say (P §VII-C);
    /// - a battery-voltage thrust compensation that is off by a constant, a drift and a ripple
    ///   (effects (h), (j); fitted);
    /// - the air the vehicle stirs up in a closed room (effect (f), horizontal gusts; fitted).
    pub fn paper() -> Self {
        let circle = [0.544, 0.386]; // P §VII-C, identified on the circle at 4 m/s
        // The circle at 4 m/s flies at c = 13.24 m/s^2, where rotor-speed drag is
        // sqrt(13.24 / g) = 1.16 times its hover value (`realistic`).
        let thrust_factor = (13.24_f64 / crate::frames::GRAVITY).sqrt();
        let [sx, sy] = PAPER_QUADRATIC_SHARE;
        Self {
            rate_loop: RateLoopParams { rate_hz: 4000.0, ..RateLoopParams::default() },
            latency: PAPER_COMMAND_LATENCY,
            noise: NoiseParams { position: 0.001, velocity: 0.01, attitude: 0.002, rate: 0.01 },
            estimate: EstimateParams { rate_hz: 200.0, delay: PAPER_ESTIMATE_DELAY },
            drag: [(1.0 - sx) * circle[0] / thrust_factor, (1.0 - sy) * circle[1] / thrust_factor, 0.0],
            drag_quadratic: [sx * circle[0] / 4.0, sy * circle[1] / 4.0, 0.0], // at |v| = 4 m/s
            thrust_error: PAPER_THRUST_ERROR,
            thrust_error_rate: 0.0004,
            thrust_error_std: 0.028,
            thrust_error_time_constant: 2.0,
            wind: WindParams { mean: [0.0; 3], gust_std: [0.125, 0.125, 0.0], gust_time_constant: 1.0 },
            ..Self::realistic()
        }
    }

    /// Checks the vehicle and every effect against its range (`scenario::bounds`), and that
    /// motor lag and gyroscopic torque come with rotors.
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        self.vehicle.validate()?;
        b::DRAG_DX.check(self.drag[0])?;
        b::DRAG_DY.check(self.drag[1])?;
        b::DRAG_DZ.check(self.drag[2])?;
        b::KH.check(self.kh)?;
        b::TORQUE_DRAG_A.check_each(&self.torque_drag_a)?;
        b::TORQUE_DRAG_B.check_each(&self.torque_drag_b)?;
        self.rate_loop.validate()?;
        b::LATENCY.check(self.latency)?;
        self.noise.validate()?;
        self.wind.validate()?;
        self.estimate.validate()?;
        b::THRUST_ERROR.check(self.thrust_error)?;
        b::THRUST_ERROR_RATE.check(self.thrust_error_rate)?;
        b::ROTOR_THRUST_SPREAD.check_each(&self.rotor_thrust_spread)?;
        b::DRAG_QUADRATIC.check_each(&self.drag_quadratic)?;
        b::THRUST_ERROR_STD.check(self.thrust_error_std)?;
        b::THRUST_ERROR_TIME_CONSTANT.check(self.thrust_error_time_constant)?;
        if self.actuation == Actuation::Ideal && (self.motor_lag || self.gyroscopic || self.thrust_error != 0.0) {
            return Err(Invalid::new(
                "plant.actuation",
                "ideal",
                "`rotors` when plant.motor_lag or plant.gyroscopic is true or plant.thrust_error is not 0",
            ));
        }
        if self.actuation == Actuation::Ideal && crate::plant::rotor_gains::varying(self) {
            return Err(Invalid::new(
                "plant.actuation",
                "ideal",
                "`rotors` when plant.thrust_error_rate, plant.thrust_error_std or plant.rotor_thrust_spread is not 0 (the ideal plant has no rotors)",
            ));
        }
        // Rotor speeds exist only with per-rotor actuation: rotor-speed drag on an ideal plant
        // would silently be constant drag.
        if self.actuation == Actuation::Ideal && self.drag_model == DragModel::RotorSpeed {
            return Err(Invalid::new(
                "plant.drag_model",
                "rotor_speed",
                "`constant` when plant.actuation is \"ideal\" (rotor speeds are modelled with `rotors` only)",
            ));
        }
        Ok(())
    }
}
