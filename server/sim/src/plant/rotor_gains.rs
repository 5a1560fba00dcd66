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
//! Both zero in every preset but `paper`; with both zero the gains are exactly the constant
//! thrust gain, so the other presets' flights are bit-identical to before.

use crate::plant::PlantParams;

/// The relative thrust of each rotor against its command at time `t` (s): `gain` is effect
/// (h)'s 1 + e, to which battery sag adds its drift times `t` and the spread each rotor's
/// own error.
#[inline]
pub(crate) fn rotor_gains(params: &PlantParams, gain: f64, t: f64) -> [f64; 4] {
    let g = gain + params.thrust_error_rate * t; // (j)
    params.rotor_thrust_spread.map(|s| g * (1.0 + s)) // (k)
}

/// Whether either effect is on: a plant with them steps alone, not in a lane pair, since the
/// pair's kernel holds one constant gain for all four rotors.
pub(crate) fn varying(params: &PlantParams) -> bool {
    params.thrust_error_rate != 0.0 || params.rotor_thrust_spread != [0.0; 4]
}
