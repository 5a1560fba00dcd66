//! Viewing flights in rerun: the sink options, the entity tree, the vehicle model, the
//! per-run logger and the default blueprint. Logging is at the control rate.

mod blueprint;
pub mod entities;
mod flight_logger;
mod guarded_sink;
mod relay;
mod sink;
mod vehicle_model;

pub use blueprint::send as send_blueprint;

/// The rerun application of the server's recordings (`quadzen fly` and `eval` log under their
/// own).
pub const SERVE_APPLICATION: &str = "quadzen serve";
pub use flight_logger::{FlightLogger, color_for, log_scene, name_slot};
pub use guarded_sink::LinkState;
pub use sink::{Sink, open, open_guarded};
