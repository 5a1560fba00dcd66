//! The drag model the controller assumes: D = diag(d_x, d_y, d_z) and k_h (P (2), (5)).

use serde::{Deserialize, Serialize};

use crate::frames::Mat3;
use crate::scenario::bounds as b;
use crate::scenario::{Invalid, ScenarioError};

/// Mass-normalised rotor-drag coefficients and the thrust model's k_h, as the controller
/// knows them. All zero is the drag-unaware controller.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragCoefficients {
    /// d_x, 1/s. Paper, circle-identified: 0.544.
    pub dx: f64,
    /// d_y, 1/s. Paper, circle-identified: 0.386.
    pub dy: f64,
    /// d_z, 1/s. The paper sets it to 0.
    pub dz: f64,
    /// k_h in c = c_cmd + k_h v_h^2 (P (5)), 1/m. Paper: 0.009.
    pub kh: f64,
}

impl DragCoefficients {
    /// No drag compensation (D = 0, k_h = 0).
    pub const NONE: Self = Self { dx: 0.0, dy: 0.0, dz: 0.0, kh: 0.0 };
    /// Identified on the circle, P §VII-C and Table I.
    pub const CIRCLE_ID: Self = Self { dx: 0.544, dy: 0.386, dz: 0.0, kh: 0.009 };
    /// Identified on the lemniscate, P §VII-C and Table I.
    pub const LEMNISCATE_ID: Self = Self { dx: 0.491, dy: 0.236, dz: 0.0, kh: 0.009 };

    /// The matrix D.
    pub fn matrix(&self) -> Mat3 {
        Mat3::from_diagonal(&crate::frames::Vec3::new(self.dx, self.dy, self.dz))
    }

    /// Whether every coefficient is a finite number.
    pub fn is_finite(&self) -> bool {
        [self.dx, self.dy, self.dz, self.kh].iter().all(|x| x.is_finite())
    }

    /// Checks coefficients from elsewhere (a command line, a search) as a scenario's
    /// `[controller] drag` is checked; the error names `source_name`, the key and its range.
    pub fn check(&self, source_name: &str) -> Result<(), ScenarioError> {
        self.validate().map_err(|e| e.in_source(source_name))
    }

    /// Checks the coefficients as `[controller] drag` (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::CONTROLLER_DX.check(self.dx)?;
        b::CONTROLLER_DY.check(self.dy)?;
        b::CONTROLLER_DZ.check(self.dz)?;
        b::CONTROLLER_KH.check(self.kh)?;
        Ok(())
    }
}
