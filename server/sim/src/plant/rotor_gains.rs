//! What each rotor gives against what the mixer asks of it, in the paper preset's error
//! sources beyond a constant thrust error (effect (h), `Plant::thrust_gain`):
//!
//! - (j) battery sag: the battery-voltage compensation of the thrust commands (P §VII-A:
//!   "we compensate the thrust commands for the varying battery voltage") drifts as the pack
//!   discharges, so the thrust error changes linearly over the flight;
//! - (k) rotor spread: four nominally equal motor and propeller pairs do not give equal
//!   thrust for the same command, so each rotor has its own relative error. The mixer
//!   assumes them equal, and the rate loop, a PD without integrator (P §VII-A), leaves the
//!   torque this makes as a steady rate error, hence a steady tilt and position offset.
//!
//! - (j) also battery ripple: under a varying load the pack's voltage moves faster than a
//!   compensation working from a filtered voltage can follow, so a common thrust error
//!   fluctuates about the drift, the same for all four rotors (they share the battery): a
//!   stationary Ornstein–Uhlenbeck process, `thrust_error_std` with correlation time
//!   `thrust_error_time_constant`, on its own random stream.
//!
//! All zero in every preset but `paper`; then the gains are exactly the constant thrust gain,
//! and no random number is drawn, so the other presets' flights are bit-identical to before.

use rand_chacha::ChaCha8Rng;

use crate::plant::wind::Wind;
use crate::plant::{PlantParams, WindParams};

/// The relative thrust of each rotor against its command at time `t` (s): `gain` is effect
/// (h)'s 1 + e, to which battery sag adds its drift times `t` and its ripple `ripple`, and the
/// spread each rotor's own error.
#[inline]
pub(crate) fn rotor_gains(params: &PlantParams, gain: f64, t: f64, ripple: f64) -> [f64; 4] {
    let g = gain + params.thrust_error_rate * t + ripple; // (j)
    params.rotor_thrust_spread.map(|s| g * (1.0 + s)) // (k)
}

/// Whether any of these effects is on: a plant with them steps alone, not in a lane pair,
/// since the pair's kernel holds one constant gain for all four rotors.
pub(crate) fn varying(params: &PlantParams) -> bool {
    params.thrust_error_rate != 0.0 || params.rotor_thrust_spread != [0.0; 4] || params.thrust_error_std != 0.0
}

/// The ripple of (j): the first axis of an Ornstein–Uhlenbeck "wind" (`plant/wind.rs`, the
/// same exact discretisation) with no mean.
#[derive(Debug, Clone)]
pub(crate) struct Ripple(Wind);

impl Ripple {
    pub fn new(params: &PlantParams) -> Self {
        let std = params.thrust_error_std;
        Self(Wind::new(&WindParams {
            mean: [0.0; 3],
            gust_std: [std, 0.0, 0.0],
            gust_time_constant: if std > 0.0 { params.thrust_error_time_constant } else { 0.0 },
        }))
    }

    pub fn reset(&mut self, rng: &mut ChaCha8Rng) {
        self.0.reset(rng);
    }

    pub fn advance(&mut self, dt: f64, rng: &mut ChaCha8Rng) {
        self.0.advance(dt, rng);
    }

    /// The common thrust error now.
    #[inline]
    pub fn now(&self) -> f64 {
        self.0.velocity().x
    }
}
