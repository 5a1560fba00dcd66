//! The scenario file as written: every section and key, decoded strictly by serde.
//! `mod.rs` validates it section by section; the checks of the sections defined here, and the
//! resolution of the plant preset, sit beside them.

use serde::{Deserialize, Serialize};

use super::EnvSpec;
use crate::control::{ControllerParams, DragCoefficients, Gains};
use crate::crash::CrashLimits;
use crate::initial::InitialOffset;
use crate::plant::{Actuation, DragModel, EstimateParams, NoiseParams, PlantParams, RateLoopParams, WindParams};
use crate::trajectory::{HeadingSpec, PathSpec};
use crate::vehicle::VehicleParams;

use super::bounds::{self as b, Limit};
use super::error::{Invalid, number, rounded};

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name, used in tables and logs.
    pub name: String,
    /// One line on what the scenario is for.
    #[serde(default)]
    pub description: String,
    /// Seeds noise, wind and random trajectories.
    #[serde(default)]
    pub seed: u64,
    /// How long to fly and what to measure.
    #[serde(default)]
    pub episode: EpisodeSpec,
    /// Vehicle parameters; defaults to the paper's racer.
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// The simulated plant.
    #[serde(default)]
    pub plant: PlantSpec,
    /// The flatness controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// The reference path.
    pub trajectory: PathSpec,
    /// The reference heading; constant 0 if absent.
    #[serde(default)]
    pub heading: HeadingSpec,
    /// Where a flight starts relative to the reference; on it if absent.
    #[serde(default)]
    pub initial: InitialOffset,
    /// When a flight counts as crashed.
    #[serde(default)]
    pub crash: CrashLimits,
    /// How the scenario is exposed as an RL environment.
    #[serde(default)]
    pub env: EnvSpec,
}

impl ScenarioFile {
    /// Checks the lengths of the string keys, which are echoed in replies and logs.
    pub(crate) fn validate_text(&self) -> Result<(), Invalid> {
        b::NAME.check_len(self.name.len())?;
        super::printable::check_name(&self.name).map_err(|(value, allowed)| Invalid::new("name", value, allowed))?;
        b::DESCRIPTION.check_len(self.description.len())
    }
}

/// The `[episode]` table: how long a flight lasts, and when its measurement starts.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeSpec {
    /// Flight time after the warm-up, s. Give this or `loops`.
    pub duration: Option<f64>,
    /// Number of loops of a periodic trajectory after the warm-up. Give this or `duration`.
    pub loops: Option<f64>,
    /// Time flown before the metrics start, s. Give this or `warmup_loops`; default 0.
    pub warmup: Option<f64>,
    /// Loops flown before the metrics start.
    pub warmup_loops: Option<f64>,
}

/// Starting point for the plant's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantPreset {
    /// Exactly the controller's model (`PlantParams::ideal`).
    Ideal,
    /// With the effects the model leaves out (`PlantParams::realistic`).
    #[default]
    Realistic,
    /// The realistic plant plus the error sources of the paper's real flights
    /// (`PlantParams::paper`, `docs/plant.md#the-paper-preset`).
    Paper,
}

/// The `[plant]` section: a preset plus any field overridden.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// `ideal`, `realistic` (default) or `paper`.
    #[serde(default)]
    pub preset: PlantPreset,
    /// The true drag, spelt as `[controller] drag` is: `{ dx, dy, dz, kh }` (d in 1/s, at
    /// hover with `drag_model = "rotor_speed"`; k_h in 1/m).
    pub drag: Option<DragCoefficients>,
    /// `constant` or `rotor_speed`.
    pub drag_model: Option<DragModel>,
    /// Diagonal of A in P (4), N s.
    pub torque_drag_a: Option<[f64; 3]>,
    /// Diagonal of B in P (4), N m s.
    pub torque_drag_b: Option<[f64; 3]>,
    /// `ideal` or `rotors`.
    pub actuation: Option<Actuation>,
    /// First-order motors on or off.
    pub motor_lag: Option<bool>,
    /// Rotor gyroscopic torque on or off.
    pub gyroscopic: Option<bool>,
    /// Rate loop (and physics) rate and gains.
    pub rate_loop: Option<RateLoopParams>,
    /// Command latency, s.
    pub latency: Option<f64>,
    /// Estimate noise.
    pub noise: Option<NoiseParams>,
    /// Wind.
    pub wind: Option<WindParams>,
    /// Sampling and delay of the state estimate.
    pub estimate: Option<EstimateParams>,
    /// Relative error of the rotors' thrust.
    pub thrust_error: Option<f64>,
    /// Drift of the thrust error (battery sag), 1/s.
    pub thrust_error_rate: Option<f64>,
    /// Standard deviation of the fluctuating common thrust error (battery ripple).
    pub thrust_error_std: Option<f64>,
    /// Its correlation time, s.
    pub thrust_error_time_constant: Option<f64>,
    /// Each rotor's own relative thrust error.
    pub rotor_thrust_spread: Option<[f64; 4]>,
    /// Drag quadratic in the airspeed, per body axis, 1/m.
    pub drag_quadratic: Option<[f64; 3]>,
}

impl PlantSpec {
    /// The preset with every given field overridden and `vehicle` inside, checked.
    pub(crate) fn resolve(&self, vehicle: &VehicleParams) -> Result<PlantParams, Invalid> {
        let mut p = match self.preset {
            PlantPreset::Ideal => PlantParams::ideal(),
            PlantPreset::Realistic => PlantParams::realistic(),
            PlantPreset::Paper => PlantParams::paper(),
        };
        p.vehicle = vehicle.clone();
        if let Some(d) = self.drag {
            p.drag = [d.dx, d.dy, d.dz];
            p.kh = d.kh;
        }
        if let Some(x) = self.drag_model {
            p.drag_model = x;
        }
        if let Some(x) = self.torque_drag_a {
            p.torque_drag_a = x;
        }
        if let Some(x) = self.torque_drag_b {
            p.torque_drag_b = x;
        }
        if let Some(x) = self.actuation {
            p.actuation = x;
        }
        if let Some(x) = self.motor_lag {
            p.motor_lag = x;
        }
        if let Some(x) = self.gyroscopic {
            p.gyroscopic = x;
        }
        if let Some(x) = self.rate_loop {
            p.rate_loop = x;
        }
        if let Some(x) = self.latency {
            p.latency = x;
        }
        if let Some(x) = self.noise {
            p.noise = x;
        }
        if let Some(x) = self.wind {
            p.wind = x;
        }
        if let Some(x) = self.estimate {
            p.estimate = x;
        }
        if let Some(x) = self.thrust_error {
            p.thrust_error = x;
        }
        if let Some(x) = self.thrust_error_rate {
            p.thrust_error_rate = x;
        }
        if let Some(x) = self.thrust_error_std {
            p.thrust_error_std = x;
        }
        if let Some(x) = self.thrust_error_time_constant {
            p.thrust_error_time_constant = x;
        }
        if let Some(x) = self.rotor_thrust_spread {
            p.rotor_thrust_spread = x;
        }
        if let Some(x) = self.drag_quadratic {
            p.drag_quadratic = x;
        }
        p.validate()?;
        Ok(p)
    }
}

/// Which controller variant flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ControllerVariant {
    /// D = 0, k_h = 0.
    #[serde(rename = "no-drag")]
    NoDrag,
    /// Compensates the drag given in `drag`.
    #[default]
    #[serde(rename = "drag-aware")]
    DragAware,
}

impl ControllerVariant {
    /// The drag model this variant's controller uses, given the coefficients of the
    /// drag-aware variant.
    pub(crate) fn drag(self, drag_aware: DragCoefficients) -> DragCoefficients {
        match self {
            ControllerVariant::NoDrag => DragCoefficients::NONE,
            ControllerVariant::DragAware => drag_aware,
        }
    }
}

/// The `[controller]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// `no-drag` or `drag-aware` (default).
    pub variant: ControllerVariant,
    /// Coefficients of the drag-aware variant; default the paper's circle-identified ones.
    pub drag: DragCoefficients,
    /// Control rate, Hz. The paper: 55.
    pub rate_hz: f64,
    /// Feedback gains.
    pub gains: Gains,
    /// Sample the rate feed-forward mid-period (`ControllerParams::rate_feedforward_midpoint`).
    pub rate_feedforward_midpoint: bool,
    /// The mass the controller believes, kg (`ControllerParams::mass`); default the plant's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Latency compensated by forward prediction, s (`ControllerParams::latency_compensation`).
    pub latency_compensation: f64,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            variant: ControllerVariant::DragAware,
            drag: DragCoefficients::CIRCLE_ID,
            rate_hz: 55.0,
            gains: Gains::default(),
            rate_feedforward_midpoint: true,
            mass: None,
            latency_compensation: 0.0,
        }
    }
}

impl EpisodeSpec {
    /// The warm-up and the measured time, s. A number of loops needs the trajectory's
    /// `period` (s), and the time it gives must lie in the time's range too, because the
    /// period can be long.
    pub(crate) fn resolve(&self, period: Option<f64>) -> Result<(f64, f64), Invalid> {
        let loops = |bound: &b::Bound, time: &b::Bound, n: f64| -> Result<f64, Invalid> {
            bound.check(n)?;
            let Some(period) = period else {
                return Err(Invalid::new(
                    bound.key,
                    "loops",
                    "only for periodic trajectories (constant-speed circle or lemniscate); use a time in s",
                ));
            };
            let t = n * period;
            if time.contains(t) {
                Ok(t)
            } else {
                Err(Invalid::number(
                    bound.key,
                    n,
                    format!(
                        "{}, and as many loops of the {} s period ({} s) must be {}",
                        bound.allowed(),
                        rounded(period),
                        rounded(t),
                        time.allowed()
                    ),
                ))
            }
        };
        let duration = match (self.duration, self.loops) {
            (Some(d), None) => b::EPISODE_DURATION.check(d)?,
            (None, Some(n)) => loops(&b::EPISODE_LOOPS, &b::EPISODE_DURATION, n)?,
            (None, None) => {
                return Err(Invalid::new("episode", "neither", "give episode.duration (s) or episode.loops"));
            }
            (Some(_), Some(_)) => {
                return Err(Invalid::new(
                    "episode",
                    "both duration and loops",
                    "give only one of episode.duration and episode.loops",
                ));
            }
        };
        let warmup = match (self.warmup, self.warmup_loops) {
            (None, None) => 0.0,
            (Some(w), None) => b::EPISODE_WARMUP.check(w)?,
            (None, Some(n)) => loops(&b::EPISODE_WARMUP_LOOPS, &b::EPISODE_WARMUP, n)?,
            (Some(_), Some(_)) => {
                return Err(Invalid::new(
                    "episode",
                    "both warmup and warmup_loops",
                    "give only one of episode.warmup and episode.warmup_loops",
                ));
            }
        };
        Ok((warmup, duration))
    }

    /// The key that sets the measured time, to name in errors about the episode's length.
    pub(crate) fn length_key(&self) -> (&'static str, f64) {
        match (self.duration, self.loops) {
            (None, Some(n)) => ("episode.loops", n),
            (d, _) => ("episode.duration", d.unwrap_or(0.0)),
        }
    }
}

impl ControllerSpec {
    /// Checks the rate, the drag coefficients and the gains. The rate must not exceed the
    /// rate loop's (`rate_loop_hz`), which is also the physics rate, nor fall so far below it
    /// that one control step runs more than `PHYSICS_STEPS_PER_CONTROL_STEP` physics steps.
    pub(crate) fn validate(&self, rate_loop_hz: f64) -> Result<(), Invalid> {
        let hz = b::CONTROL_RATE_HZ.check(self.rate_hz)?;
        if hz > rate_loop_hz {
            return Err(Invalid::number(
                b::CONTROL_RATE_HZ.key,
                hz,
                format!("a rate in Hz, > 0 and <= plant.rate_loop.rate_hz ({})", number(rate_loop_hz)),
            ));
        }
        let steps = crate::plant::physics_steps(1.0 / hz, rate_loop_hz);
        let Limit { name, max } = b::PHYSICS_STEPS_PER_CONTROL_STEP;
        if steps > max as f64 {
            return Err(Invalid::number(
                b::CONTROL_RATE_HZ.key,
                hz,
                format!(
                    "a rate in Hz, <= plant.rate_loop.rate_hz = {} and >= about plant.rate_loop.rate_hz / {max} = {}: \
                     at most {max} {name}, round(plant.rate_loop.rate_hz / controller.rate_hz), where this rate \
                     gives {}",
                    number(rate_loop_hz),
                    rounded(rate_loop_hz / max as f64),
                    rounded(steps)
                ),
            ));
        }
        b::LATENCY_COMPENSATION.check(self.latency_compensation)?;
        self.drag.validate()?;
        if let Some(m) = self.mass {
            b::CONTROLLER_MASS.check(m)?;
        }
        self.gains.validate()
    }

    /// The controller's parameters: this variant's drag, the gains, and the feed-forward
    /// sampling.
    pub(crate) fn params(&self) -> ControllerParams {
        ControllerParams {
            drag: self.variant.drag(self.drag),
            gains: self.gains,
            rate_feedforward_midpoint: self.rate_feedforward_midpoint,
            mass: self.mass,
            latency_compensation: self.latency_compensation,
        }
    }
}
