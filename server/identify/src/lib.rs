//! # quadzen-identify
//!
//! Identification of the rotor-drag coefficients D = diag(d_x, d_y, d_z) and k_h by flying one
//! trajectory again and again, as in Faessler, Franchi, Scaramuzza (RA-L 2018) §VI and §VII-C:
//! every cost evaluation is one closed-loop flight of the scenario under the drag-aware
//! controller with trial coefficients, its cost the tracking error E_a, P (39), and a
//! gradient-free Nelder–Mead search (argmin's) minimises it.
//!
//! - Stops when every coefficient changes by less than a tolerance in one iteration, or at an
//!   iteration limit ([`IdentifyConfig::tol`], [`IdentifyConfig::max_iter`]).
//! - Saves its simplex after every iteration and resumes from it
//!   ([`IdentifyConfig::checkpoint`]); a resumed run ends exactly where an uninterrupted one
//!   does.
//! - Flies the points an iteration may need in parallel, ahead of the solver's request.
//!
//! ```
//! use quadzen_identify::{IdentifyConfig, identify};
//! use quadzen_sim::scenario::Scenario;
//!
//! let scenario = Scenario::from_toml(
//!     r#"
//!     name = "circle"
//!     [episode]
//!     loops = 1
//!     [trajectory]
//!     kind = "circle"
//!     center = [0.0, 0.0, 2.0]
//!     radius = 1.8
//!     speed = 4.0
//!     "#,
//!     "example",
//! )?;
//! let mut config = IdentifyConfig::new(scenario);
//! config.loops = 1.0;
//! config.max_iter = 5;
//! let outcome = identify(&config, |record| println!("{}: E_a {} m", record.iteration, record.best_cost))?;
//! assert!(outcome.cost <= outcome.start_cost);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod checkpoint;
mod coefficient;
mod config;
mod cost;
mod error;
mod fragment;
mod gain;
mod outcome;
mod search;
mod simplex;
mod tune;

pub use coefficient::Coefficient;
pub use config::IdentifyConfig;
pub use cost::flight_cost;
pub use error::IdentifyError;
pub use fragment::{controller_toml, drag_list, gains_toml, read_controller_toml};
pub use gain::Gain;
pub use outcome::{IdentifyOutcome, IterationRecord, StopReason};
pub use search::{evaluate, identify};
pub use tune::{Evaluation, FIRST_HELD_OUT_SEED, TuneConfig, TuneOutcome, evaluate_gains, held_out_scenario, tune};
