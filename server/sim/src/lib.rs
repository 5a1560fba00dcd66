//! # quadzen-sim
//!
//! The simulation core of quadzen: a quadrotor subject to rotor drag after Faessler, Franchi
//! and Scaramuzza, "Differential Flatness of Quadrotor Dynamics Subject to Rotor Drag"
//! (RA-L 2018), the paper's flatness-based controller, reference trajectories, scenarios, and
//! the reinforcement-learning environment built on them. It does no I/O beyond parsing
//! scenario text: no network, no viewer (the `quadzen` binary adds those).
//!
//! Equation references read `P (n)` for the paper and `TR (n)` for its technical report;
//! `docs/reference-choices.md` gives the choices taken from the paper's reference code and
//! `docs/checks.md` the checks that hold the code to the paper. Frames and units are set out
//! in [`frames`].
//!
//! ## The layers, bottom up
//!
//! - [`frames`]: vectors, rotations, gravity.
//! - [`trajectory`]: the flat outputs (position, its derivatives, heading) of every path kind;
//!   each kind's TOML spec sits beside its geometry.
//! - [`control`]: the flatness controller, P (31)-(38), with or without drag compensation.
//! - [`plant`]: the vehicle under rotor drag, P (1)-(5), plus what real flights add (motor lag,
//!   rate loop and mixer saturation, latency, noise, wind).
//! - [`Flight`]: one plant, one controller and one reference stepped together at the control
//!   rate; [`fly`] flies a scenario end to end into a [`FlightReport`] (E_a of P (39)).
//! - [`scenario`]: a TOML file parsed once (`scenario::ScenarioFile`, the low level) into a
//!   validated, immutable [`scenario::Scenario`] (the high level); every check sits beside its
//!   type, and `scenario::bounds` lists every limit.
//! - [`env`]: a scenario as a gymnasium-style env: the observation layout (`env::ObsLayout`),
//!   the action mapping, the reward, episode ends, domain randomisation, and
//!   [`env::TrackEnvBatch`], N envs stepped in parallel into flat columns for the wire.
//! - [`render`]: software frames of a flight (`rgb_array`).
//!
//! Every item has one path: the modules above are public with curated contents, and the small
//! ones (crash, flight, initial, metrics, report, vehicle) are private with their items here.

pub mod control;
pub mod env;
pub mod frames;
pub mod plant;
pub mod render;
pub mod scenario;
pub mod trajectory;

mod crash;
mod flight;
mod initial;
mod metrics;
mod report;
mod vehicle;

pub use crash::{Crash, CrashLimits};
pub use flight::{Flight, StepRecord};
pub use initial::InitialOffset;
pub use metrics::{SPEED_BIN_WIDTH, SpeedBins, TrackingStats, TrackingSummary};
pub use report::{FlightReport, fly};
pub use vehicle::VehicleParams;
