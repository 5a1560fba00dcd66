//! The controller gains a tuning can vary (`quadzen_sim::control::Gains`), by their TOML names.

use std::fmt;

use quadzen_sim::control::Gains;
use serde::{Deserialize, Serialize};

use crate::error::IdentifyError;

/// One tunable entry of [`Gains`], named as in `[controller] gains`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gain {
    /// Horizontal position gain k_p,xy, 1/s^2.
    KpXy,
    /// Horizontal velocity gain k_d,xy, 1/s.
    KdXy,
    /// Vertical position gain k_p,z, 1/s^2.
    KpZ,
    /// Vertical velocity gain k_d,z, 1/s.
    KdZ,
    /// Roll and pitch attitude gain, 1/s.
    KRp,
    /// Yaw attitude gain, 1/s.
    KYaw,
    /// Horizontal integral gain, 1/s^3.
    KiXy,
    /// Vertical integral gain, 1/s^3.
    KiZ,
    /// Anti-windup clamp of the horizontal integral, m/s^2.
    IntegralLimitXy,
    /// Anti-windup clamp of the vertical integral, m/s^2.
    IntegralLimitZ,
    /// Horizontal position error clamp, m.
    MaxPosErrXy,
    /// Vertical position error clamp, m.
    MaxPosErrZ,
    /// Horizontal velocity error clamp, m/s.
    MaxVelErrXy,
    /// Vertical velocity error clamp, m/s.
    MaxVelErrZ,
}

impl Gain {
    /// Every tunable gain.
    pub const ALL: [Self; 14] = [
        Self::KpXy,
        Self::KdXy,
        Self::KpZ,
        Self::KdZ,
        Self::KRp,
        Self::KYaw,
        Self::KiXy,
        Self::KiZ,
        Self::IntegralLimitXy,
        Self::IntegralLimitZ,
        Self::MaxPosErrXy,
        Self::MaxPosErrZ,
        Self::MaxVelErrXy,
        Self::MaxVelErrZ,
    ];

    /// What `quadzen tune` varies unless told otherwise: the feedback gains per axis group,
    /// the tilt gain and the integral gains. Not the yaw gain (a constant heading leaves it
    /// little to do) nor the clamps (docs/tuning.md, What is tuned).
    pub const DEFAULT: [Self; 7] = [Self::KpXy, Self::KdXy, Self::KpZ, Self::KdZ, Self::KRp, Self::KiXy, Self::KiZ];

    /// The name in `[controller] gains` and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::KpXy => "kp_xy",
            Self::KdXy => "kd_xy",
            Self::KpZ => "kp_z",
            Self::KdZ => "kd_z",
            Self::KRp => "k_rp",
            Self::KYaw => "k_yaw",
            Self::KiXy => "ki_xy",
            Self::KiZ => "ki_z",
            Self::IntegralLimitXy => "integral_limit_xy",
            Self::IntegralLimitZ => "integral_limit_z",
            Self::MaxPosErrXy => "max_pos_err_xy",
            Self::MaxPosErrZ => "max_pos_err_z",
            Self::MaxVelErrXy => "max_vel_err_xy",
            Self::MaxVelErrZ => "max_vel_err_z",
        }
    }

    /// The first simplex step from `start`: a quarter of it, or, from zero (an integral that
    /// is off), a step of the size the gain takes when it is on.
    pub fn default_step(self, start: f64) -> f64 {
        let from_zero = match self {
            Self::KiXy | Self::KiZ => 4.0,
            Self::KpXy | Self::KpZ => 5.0,
            Self::KdXy | Self::KdZ | Self::KYaw => 1.0,
            Self::KRp => 3.0,
            Self::IntegralLimitXy | Self::IntegralLimitZ => 0.5,
            Self::MaxPosErrXy | Self::MaxPosErrZ | Self::MaxVelErrXy | Self::MaxVelErrZ => 0.2,
        };
        if start > 0.0 { 0.25 * start } else { from_zero }
    }

    /// This gain's value in `g`.
    pub fn get(self, g: &Gains) -> f64 {
        let mut copy = *g;
        *self.field(&mut copy)
    }

    /// Sets this gain in `g`.
    pub fn set(self, g: &mut Gains, value: f64) {
        *self.field(g) = value;
    }

    fn field(self, g: &mut Gains) -> &mut f64 {
        match self {
            Self::KpXy => &mut g.kp_xy,
            Self::KdXy => &mut g.kd_xy,
            Self::KpZ => &mut g.kp_z,
            Self::KdZ => &mut g.kd_z,
            Self::KRp => &mut g.k_rp,
            Self::KYaw => &mut g.k_yaw,
            Self::KiXy => &mut g.ki_xy,
            Self::KiZ => &mut g.ki_z,
            Self::IntegralLimitXy => &mut g.integral_limit_xy,
            Self::IntegralLimitZ => &mut g.integral_limit_z,
            Self::MaxPosErrXy => &mut g.max_pos_err_xy,
            Self::MaxPosErrZ => &mut g.max_pos_err_z,
            Self::MaxVelErrXy => &mut g.max_vel_err_xy,
            Self::MaxVelErrZ => &mut g.max_vel_err_z,
        }
    }

    /// Parses a comma-separated list such as `kp_xy,kd_xy`: at least one name, each at most
    /// once.
    pub fn parse_list(s: &str) -> Result<Vec<Self>, IdentifyError> {
        let mut list = Vec::new();
        for part in s.split(',').map(str::trim) {
            let g = Self::ALL.into_iter().find(|g| g.name() == part).ok_or_else(|| IdentifyError::UnknownGain {
                name: part.to_string(),
                allowed: list_names(&Self::ALL),
            })?;
            if list.contains(&g) {
                return Err(IdentifyError::DuplicateParameter { name: g.name() });
            }
            list.push(g);
        }
        Ok(list)
    }
}

impl fmt::Display for Gain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `kp_xy,kd_xy,...`.
pub(crate) fn list_names(gains: &[Gain]) -> String {
    gains.iter().map(|g| g.name()).collect::<Vec<_>>().join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_gain_reads_and_writes_its_own_field() {
        for (i, gain) in Gain::ALL.into_iter().enumerate() {
            let mut g = Gains::default();
            gain.set(&mut g, 100.0 + i as f64);
            assert_eq!(gain.get(&g), 100.0 + i as f64);
            let others = Gain::ALL.into_iter().filter(|o| *o != gain);
            assert!(others.clone().all(|o| o.get(&g) == o.get(&Gains::default())), "{gain}");
            // The TOML name is the field's name.
            let json = serde_json::to_value(g).expect("gains serialise");
            assert_eq!(json[gain.name()], 100.0 + i as f64, "{gain}");
        }
    }

    #[test]
    fn lists_parse_and_refuse_unknown_and_repeated_names() {
        assert_eq!(Gain::parse_list("kp_xy, ki_z").expect("list"), vec![Gain::KpXy, Gain::KiZ]);
        let e = Gain::parse_list("kp_xy,kp").expect_err("unknown");
        assert!(e.to_string().contains("`kp`") && e.to_string().contains("kd_xy"), "{e}");
        assert!(Gain::parse_list("kd_z,kd_z").is_err());
    }
}
