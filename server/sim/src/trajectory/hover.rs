//! Hover: a fixed point, every derivative zero; and `kind = "hover"`, the spec it is built from.

use serde::{Deserialize, Serialize};

use super::phase::Jet;
use super::spec::{TrajectoryError, default_center, point};
use crate::frames::Vec3;
use crate::scenario::bounds as b;

/// A fixed position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hover {
    position: Vec3,
}

impl Hover {
    /// Hover at `position` (m, world frame).
    pub(crate) fn new(position: Vec3) -> Self {
        Self { position }
    }

    /// The position with zero velocity, acceleration, jerk and snap.
    #[inline]
    pub(crate) fn jet(&self) -> Jet {
        let mut jet = Jet::default();
        jet.0[0] = self.position;
        jet
    }
}

/// `kind = "hover"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HoverSpec {
    /// Position, m (default `[0, 0, 2]`).
    pub position: [f64; 3],
}

impl Default for HoverSpec {
    fn default() -> Self {
        Self { position: default_center() }
    }
}

impl HoverSpec {
    /// Checks the position and builds the hover.
    pub(crate) fn build(&self) -> Result<Hover, TrajectoryError> {
        const POSITION_KEYS: [&str; 3] = ["trajectory.position[0]", "trajectory.position[1]", "trajectory.position[2]"];
        Ok(Hover::new(point(&POSITION_KEYS, &b::POSITION, self.position)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_jet_is_the_point_with_zero_derivatives() {
        let p = Vec3::new(1.0, 2.0, 3.0);
        let jet = Hover::new(p).jet();
        assert_eq!(jet.0[0], p);
        assert!(jet.0[1..].iter().all(|d| *d == Vec3::zeros()));
    }
}
