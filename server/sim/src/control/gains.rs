//! Gains and limits of the position and attitude controllers (docs/reference-choices.md, Gains and clamps).

use serde::{Deserialize, Serialize};

use crate::scenario::Invalid;
use crate::scenario::bounds as b;

/// Feedback gains of the cascaded controller, P (32) and the attitude law of Faessler 2015.
/// Defaults are the paper's public code (docs/reference-choices.md, Gains and clamps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    /// Horizontal position gain, 1/s^2. Default 10.
    pub kp_xy: f64,
    /// Horizontal velocity gain, 1/s. Default 4.
    pub kd_xy: f64,
    /// Vertical position gain, 1/s^2. Default 15 (the racer used 20).
    pub kp_z: f64,
    /// Vertical velocity gain, 1/s. Default 6.
    pub kd_z: f64,
    /// Roll and pitch attitude gain, 1/s. Default 12.
    pub k_rp: f64,
    /// Yaw attitude gain, 1/s. Default 5 (the racer used 4).
    pub k_yaw: f64,
    /// Clamp on the horizontal position error, m. Default 0.6.
    pub max_pos_err_xy: f64,
    /// Clamp on the vertical position error, m. Default 0.3.
    pub max_pos_err_z: f64,
    /// Clamp on the horizontal velocity error, m/s. Default 1.0.
    pub max_vel_err_xy: f64,
    /// Clamp on the vertical velocity error, m/s. Default 0.75 (the racer used 1.0).
    pub max_vel_err_z: f64,
    /// Floor on the collective thrust a_des . z_B before the k_h term, m/s^2. Default 1.
    pub min_collective: f64,
    /// Horizontal integral gain on the position error, 1/s^3 (`control/integral.rs`).
    /// Default 0: off, the paper's PD loop.
    pub ki_xy: f64,
    /// Vertical integral gain on the position error, 1/s^3. Default 0: off.
    pub ki_z: f64,
    /// Anti-windup clamp on the horizontal integral acceleration, m/s^2. Default 2.
    pub integral_limit_xy: f64,
    /// Anti-windup clamp on the vertical integral acceleration, m/s^2. Default 2.
    pub integral_limit_z: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            kp_xy: 10.0,
            kd_xy: 4.0,
            kp_z: 15.0,
            kd_z: 6.0,
            k_rp: 12.0,
            k_yaw: 5.0,
            max_pos_err_xy: 0.6,
            max_pos_err_z: 0.3,
            max_vel_err_xy: 1.0,
            max_vel_err_z: 0.75,
            min_collective: 1.0,
            ki_xy: 0.0,
            ki_z: 0.0,
            integral_limit_xy: 2.0,
            integral_limit_z: 2.0,
        }
    }
}

impl Gains {
    /// Feed-forward only: every feedback gain zero. For checking the flatness terms alone.
    pub fn feed_forward_only() -> Self {
        Self { kp_xy: 0.0, kd_xy: 0.0, kp_z: 0.0, kd_z: 0.0, k_rp: 0.0, k_yaw: 0.0, ..Self::default() }
    }

    /// Checks every gain and clamp against its range (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::KP_XY.check(self.kp_xy)?;
        b::KD_XY.check(self.kd_xy)?;
        b::KP_Z.check(self.kp_z)?;
        b::KD_Z.check(self.kd_z)?;
        b::K_RP.check(self.k_rp)?;
        b::K_YAW.check(self.k_yaw)?;
        b::MAX_POS_ERR_XY.check(self.max_pos_err_xy)?;
        b::MAX_POS_ERR_Z.check(self.max_pos_err_z)?;
        b::MAX_VEL_ERR_XY.check(self.max_vel_err_xy)?;
        b::MAX_VEL_ERR_Z.check(self.max_vel_err_z)?;
        b::MIN_COLLECTIVE.check(self.min_collective)?;
        b::KI_XY.check(self.ki_xy)?;
        b::KI_Z.check(self.ki_z)?;
        b::INTEGRAL_LIMIT_XY.check(self.integral_limit_xy)?;
        b::INTEGRAL_LIMIT_Z.check(self.integral_limit_z)?;
        Ok(())
    }

    /// Whether the position loop has an integral term (either integral gain non-zero).
    pub fn has_integral(&self) -> bool {
        self.ki_xy != 0.0 || self.ki_z != 0.0
    }
}
