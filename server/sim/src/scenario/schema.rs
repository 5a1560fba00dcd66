//! The scenario file as written: every section and key, decoded strictly by serde.
//! `mod.rs` validates it and resolves presets into the typed parameters.

use serde::{Deserialize, Serialize};

use crate::control::{DragCoefficients, Gains};
use crate::crash::CrashLimits;
use crate::env::EnvSpec;
use crate::plant::{Actuation, DragModel, NoiseParams, RateLoopParams, WindParams};
use crate::trajectory::{HeadingSpec, PathSpec};
use crate::vehicle::VehicleParams;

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
    pub run: RunSpec,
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
    /// When a flight counts as crashed.
    #[serde(default)]
    pub crash: CrashLimits,
    /// How the scenario is exposed as an RL environment.
    #[serde(default)]
    pub env: EnvSpec,
}

/// Duration and measurement window.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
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
}

/// The `[plant]` section: a preset plus any field overridden.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// `ideal` or `realistic` (default).
    #[serde(default)]
    pub preset: PlantPreset,
    /// True (d_x, d_y, d_z), 1/s; at hover with `drag_model = "rotor_speed"`.
    pub drag: Option<[f64; 3]>,
    /// True k_h, 1/m.
    pub kh: Option<f64>,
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
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            variant: ControllerVariant::DragAware,
            drag: DragCoefficients::CIRCLE_ID,
            rate_hz: 55.0,
            gains: Gains::default(),
            rate_feedforward_midpoint: true,
        }
    }
}
