//! Hover: a fixed point, every derivative zero.

use super::phase::Jet;
use crate::frames::Vec3;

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
