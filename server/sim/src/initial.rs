//! Where a flight starts relative to its reference: the `[initial]` section. A flight starts on
//! the reference (position, velocity, attitude, rates and rotor thrusts trimmed to it) plus
//! this offset, fixed or drawn afresh at every reset, so that recovering from a bad start can
//! be learned and measured.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::frames::{Quat, Vec3};
use crate::scenario::Invalid;
use crate::scenario::bounds as b;

/// The `[initial]` section: an offset from the reference's state at t = 0, and how far each
/// component of it is drawn around that offset at every reset.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialOffset {
    /// Position offset, world, m.
    pub position: [f64; 3],
    /// Velocity offset, world, m/s.
    pub velocity: [f64; 3],
    /// Attitude offset, a rotation vector in the body frame (about x_B, y_B, z_B), rad: the
    /// vehicle starts at `q_ref * exp(attitude)`.
    pub attitude: [f64; 3],
    /// Body-rate offset, body frame, rad/s.
    pub rates: [f64; 3],
    /// Each position component is drawn uniformly in `position ± position_spread` per reset.
    pub position_spread: [f64; 3],
    /// As `position_spread`, for the velocity.
    pub velocity_spread: [f64; 3],
    /// As `position_spread`, for the attitude's rotation vector.
    pub attitude_spread: [f64; 3],
    /// As `position_spread`, for the body rates.
    pub rates_spread: [f64; 3],
}

/// One drawn offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StateOffset {
    pub p: Vec3,
    pub v: Vec3,
    /// Body-frame rotation applied after the reference attitude.
    pub q: Quat,
    pub w: Vec3,
}

/// Mixed into the reset seed so that the start draws are a stream of their own, apart from
/// the plant's wind and noise streams of the same seed.
const STREAM: u64 = 0x1A17_1A10_FF5E_7000;

impl InitialOffset {
    /// Whether every offset and spread is zero: the flight starts exactly on the reference.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every component against its range (`scenario::bounds`), and that no start can
    /// lie beyond `max_position_error` from the reference, where every episode would end in
    /// its first step.
    pub(crate) fn validate(&self, max_position_error: f64) -> Result<(), Invalid> {
        b::INITIAL_POSITION.check_each(&self.position)?;
        b::INITIAL_VELOCITY.check_each(&self.velocity)?;
        b::INITIAL_ATTITUDE.check_each(&self.attitude)?;
        b::INITIAL_RATES.check_each(&self.rates)?;
        b::INITIAL_POSITION_SPREAD.check_each(&self.position_spread)?;
        b::INITIAL_VELOCITY_SPREAD.check_each(&self.velocity_spread)?;
        b::INITIAL_ATTITUDE_SPREAD.check_each(&self.attitude_spread)?;
        b::INITIAL_RATES_SPREAD.check_each(&self.rates_spread)?;
        let farthest = Vec3::from(self.position).abs() + Vec3::from(self.position_spread);
        if farthest.norm() >= max_position_error {
            return Err(Invalid::number(
                b::INITIAL_POSITION.key,
                Vec3::from(self.position).norm(),
                format!(
                    "an offset whose farthest draw, |position| + position_spread per axis ({} m), lies within \
                     crash.max_position_error = {} m: a start beyond it ends every episode in its first step",
                    crate::scenario::rounded(farthest.norm()),
                    crate::scenario::rounded(max_position_error)
                ),
            ));
        }
        Ok(())
    }

    /// The offset of the flight reset with `seed`. Draws nothing when no spread is set, so a
    /// fixed offset is the same at every reset.
    pub(crate) fn draw(&self, seed: u64) -> StateOffset {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ STREAM);
        let mut around = |centre: [f64; 3], spread: [f64; 3]| {
            Vec3::from_fn(|i, _| {
                if spread[i] > 0.0 { centre[i] + rng.random_range(-spread[i]..=spread[i]) } else { centre[i] }
            })
        };
        StateOffset {
            p: around(self.position, self.position_spread),
            v: around(self.velocity, self.velocity_spread),
            q: Quat::from_scaled_axis(around(self.attitude, self.attitude_spread)),
            w: around(self.rates, self.rates_spread),
        }
    }
}
