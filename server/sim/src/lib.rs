//! # quadzen-sim
//!
//! The simulation core of quadzen: a quadrotor subject to rotor drag after Faessler, Franchi
//! and Scaramuzza, "Differential Flatness of Quadrotor Dynamics Subject to Rotor Drag"
//! (RA-L 2018), the paper's flatness-based controller, reference trajectories, and scenarios.
//!
//! Equation references read `P (n)` for the paper and `TR (n)` for its technical report.
//! Frames and units are set out in [`frames`]. This crate does no I/O beyond parsing scenario
//! text: no network, no viewer.

pub mod control;
pub mod crash;
pub mod env;
pub mod flight;
pub mod frames;
pub mod metrics;
pub mod plant;
/// Software frames of a flight for gymnasium's `rgb_array` render mode.
pub mod render;
pub mod run;
pub mod scenario;
pub mod trajectory;
pub mod vehicle;

pub use control::{Controller, ControllerParams, DragCoefficients, Gains, RateCommand};
pub use crash::{Crash, CrashLimits};
pub use flight::{Flight, StepRecord};
pub use metrics::{TrackingStats, TrackingSummary};
pub use plant::{Plant, PlantParams};
pub use run::{FlightReport, fly};
pub use scenario::{Scenario, ScenarioCost, ScenarioError};
pub use trajectory::{FlatOutput, Reference};
pub use vehicle::VehicleParams;
