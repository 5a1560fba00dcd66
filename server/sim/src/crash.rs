//! When a flight counts as crashed: the ground, a box around the arena, a position error.

use serde::{Deserialize, Serialize};

use crate::frames::Vec3;
use crate::scenario::Invalid;
use crate::scenario::bounds as b;

/// Limits whose crossing ends a flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrashLimits {
    /// Height of the ground, m: below it the vehicle has crashed.
    pub ground_z: f64,
    /// Lower corner of the allowed box, world, m.
    pub box_min: [f64; 3],
    /// Upper corner of the allowed box, world, m.
    pub box_max: [f64; 3],
    /// Largest allowed |p - p_ref|, m.
    pub max_position_error: f64,
}

impl Default for CrashLimits {
    fn default() -> Self {
        Self { ground_z: 0.0, box_min: [-20.0, -20.0, -1.0], box_max: [20.0, 20.0, 20.0], max_position_error: 2.0 }
    }
}

/// Why a flight ended early.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Crash {
    /// Went below `ground_z`.
    Ground,
    /// Left the box.
    OutOfBounds,
    /// Strayed more than `max_position_error` from the reference.
    PositionError,
    /// The state stopped being finite.
    Diverged,
}

impl Crash {
    /// Every cause.
    pub const ALL: [Crash; 4] = [Crash::Ground, Crash::OutOfBounds, Crash::PositionError, Crash::Diverged];

    /// The code of the cause in a batch's `crash` column (0 is no crash); the wire's
    /// `Crash` enum (quadzen-protocol) gives the same numbers, and the server checks that.
    pub fn code(self) -> u8 {
        match self {
            Crash::Ground => 1,
            Crash::OutOfBounds => 2,
            Crash::PositionError => 3,
            Crash::Diverged => 4,
        }
    }
}

impl std::fmt::Display for Crash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Crash::Ground => "hit the ground",
            Crash::OutOfBounds => "left the arena box",
            Crash::PositionError => "exceeded the position-error limit",
            Crash::Diverged => "state diverged (not finite)",
        })
    }
}

impl CrashLimits {
    /// The crash, if any, for position `p` and reference position `p_ref`.
    pub fn check(&self, p: &Vec3, p_ref: &Vec3) -> Option<Crash> {
        if !p.iter().all(|x| x.is_finite()) {
            return Some(Crash::Diverged);
        }
        if p.z < self.ground_z {
            return Some(Crash::Ground);
        }
        if (0..3).any(|i| p[i] < self.box_min[i] || p[i] > self.box_max[i]) {
            return Some(Crash::OutOfBounds);
        }
        if (p - p_ref).norm() > self.max_position_error {
            return Some(Crash::PositionError);
        }
        None
    }

    /// Checks every limit against its range (`scenario::bounds`) and that the box is not
    /// empty.
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::GROUND_Z.check(self.ground_z)?;
        b::BOX_MIN.check_each(&self.box_min)?;
        b::BOX_MAX.check_each(&self.box_max)?;
        for i in 0..3 {
            if self.box_min[i] >= self.box_max[i] {
                return Err(Invalid::number(format!("crash.box_min[{i}]"), self.box_min[i], "below crash.box_max"));
            }
        }
        b::MAX_POSITION_ERROR.check(self.max_position_error)?;
        Ok(())
    }
}
