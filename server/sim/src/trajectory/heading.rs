//! The heading flat output psi(t) (P (9)) and its first two derivatives; and the `[heading]`
//! table, the spec it is built from.

use serde::{Deserialize, Deserializer, Serialize};

use super::spec::{Decoded, TrajectoryError, decode, within};
use crate::frames::Vec3;
use crate::scenario::bounds as b;

/// Below this horizontal speed (m/s) the velocity heading is undefined in practice (atan2 of
/// noise), so [`Heading::Velocity`] falls back to psi = 0 with zero derivatives.
pub(crate) const MIN_HEADING_SPEED: f64 = 1e-3;

/// How the heading is chosen; validated values (see [`HeadingSpec`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Heading {
    /// A fixed heading, rad.
    Constant {
        /// Heading, rad.
        psi: f64,
    },
    /// `psi = psi0 + rate t`, left unwrapped so that it is smooth for every t.
    Rate {
        /// Heading at t = 0, rad.
        psi0: f64,
        /// Heading rate, rad/s.
        rate: f64,
    },
    /// Along the horizontal velocity, `psi = atan2(v_y, v_x)` in (-pi, pi]; psi = 0 with zero
    /// derivatives while the horizontal speed is below [`MIN_HEADING_SPEED`].
    Velocity,
}

/// psi and its first two time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct HeadingJet {
    /// psi, rad.
    pub(crate) psi: f64,
    /// psi', rad/s.
    pub(crate) psi_dot: f64,
    /// psi'', rad/s^2.
    pub(crate) psi_ddot: f64,
}

impl Heading {
    /// The heading at time `t` on a path with velocity `v`, acceleration `a` and jerk `j`.
    #[inline]
    pub(crate) fn at(&self, t: f64, v: &Vec3, a: &Vec3, j: &Vec3) -> HeadingJet {
        match *self {
            Heading::Constant { psi } => HeadingJet { psi, ..HeadingJet::default() },
            Heading::Rate { psi0, rate } => HeadingJet { psi: psi0 + rate * t, psi_dot: rate, psi_ddot: 0.0 },
            Heading::Velocity => along_velocity(v, a, j),
        }
    }
}

/// `psi = atan2(v_y, v_x)` differentiated twice. With `N = v_x a_y - v_y a_x` and
/// `D = v_x^2 + v_y^2`: `psi' = N / D`, and by the quotient rule with `N' = v_x j_y - v_y j_x`
/// (the `a_x a_y` terms cancel) and `D' = 2 (v_x a_x + v_y a_y)`:
/// `psi'' = (N' D - N D') / D^2`.
#[inline]
fn along_velocity(v: &Vec3, a: &Vec3, j: &Vec3) -> HeadingJet {
    let d = v.x * v.x + v.y * v.y;
    if d < MIN_HEADING_SPEED * MIN_HEADING_SPEED {
        return HeadingJet::default();
    }
    let n = v.x * a.y - v.y * a.x;
    let n_dot = v.x * j.y - v.y * j.x;
    let d_dot = 2.0 * (v.x * a.x + v.y * a.y);
    HeadingJet { psi: v.y.atan2(v.x), psi_dot: n / d, psi_ddot: (n_dot * d - n * d_dot) / (d * d) }
}

/// The heading, as read from the `[heading]` table (tag `kind`).
///
/// It is decoded through one struct of keys per kind (`HeadingTable`), so that a scenario can
/// decode a kind's keys alone to name the key of an error ([`decode_keys`](Self::decode_keys)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", from = "HeadingTable")]
pub enum HeadingSpec {
    /// A fixed heading.
    Constant {
        /// Heading, rad (default 0).
        psi: f64,
    },
    /// A constant heading rate: `psi = psi0 + rate t`, not wrapped.
    Rate {
        /// Heading at t = 0, rad (default 0).
        psi0: f64,
        /// Heading rate, rad/s (required).
        rate: f64,
    },
    /// Along the horizontal velocity, `psi = atan2(v_y, v_x)`. While the horizontal speed is
    /// below 1e-3 m/s (hover, the start of a ramp, the top of a vertical circle) the heading
    /// is 0 with zero derivatives, so it jumps there. It has no keys: any other than `kind` is
    /// rejected.
    Velocity {},
}

/// The `[heading]` table as decoded: the keys of each kind, without `kind`. Serde's messages
/// call it `HeadingSpec`, as they did before it existed.
#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", expecting = "internally tagged enum HeadingSpec")]
enum HeadingTable {
    Constant(ConstantKeys),
    Rate(RateKeys),
    Velocity(VelocityKeys),
}

/// `kind = "constant"`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConstantKeys {
    #[serde(default)]
    psi: f64,
}

/// `kind = "rate"`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RateKeys {
    #[serde(default)]
    psi0: f64,
    rate: f64,
}

/// `kind = "velocity"`: no keys.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VelocityKeys {}

impl From<HeadingTable> for HeadingSpec {
    fn from(table: HeadingTable) -> Self {
        match table {
            HeadingTable::Constant(ConstantKeys { psi }) => HeadingSpec::Constant { psi },
            HeadingTable::Rate(RateKeys { psi0, rate }) => HeadingSpec::Rate { psi0, rate },
            HeadingTable::Velocity(VelocityKeys {}) => HeadingSpec::Velocity {},
        }
    }
}

impl Default for HeadingSpec {
    /// A constant heading of 0.
    fn default() -> Self {
        HeadingSpec::Constant { psi: 0.0 }
    }
}

impl HeadingSpec {
    /// Decodes `keys`, a `[heading]` table without its `kind`, as the keys of `kind`; `None`
    /// for an unknown kind. Serde reads a tagged table whole before it looks at the kind, so
    /// an error inside it names neither the key nor its line; decoding the kind's keys alone
    /// names both.
    pub(crate) fn decode_keys<'de, D: Deserializer<'de>>(kind: &str, keys: D) -> Option<Decoded<D::Error>> {
        Some(match kind {
            "constant" => decode::<ConstantKeys, D>(keys),
            "rate" => decode::<RateKeys, D>(keys),
            "velocity" => decode::<VelocityKeys, D>(keys),
            _ => return None,
        })
    }

    /// Validates the heading.
    pub(crate) fn build(&self) -> Result<Heading, TrajectoryError> {
        Ok(match *self {
            HeadingSpec::Constant { psi } => Heading::Constant { psi: within(&b::PSI, psi)? },
            HeadingSpec::Rate { psi0, rate } => {
                Heading::Rate { psi0: within(&b::PSI0, psi0)?, rate: within(&b::HEADING_RATE, rate)? }
            }
            HeadingSpec::Velocity {} => Heading::Velocity,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth non-circular planar velocity profile with its derivatives.
    fn motion(t: f64) -> (Vec3, Vec3, Vec3) {
        let v = Vec3::new(1.0 + 0.5 * t.cos(), 2.0 * (0.7 * t).sin(), 0.3);
        let a = Vec3::new(-0.5 * t.sin(), 1.4 * (0.7 * t).cos(), 0.0);
        let j = Vec3::new(-0.5 * t.cos(), -0.98 * (0.7 * t).sin(), 0.0);
        (v, a, j)
    }

    fn wrap(angle: f64) -> f64 {
        (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    }

    #[test]
    fn velocity_heading_derivatives_match_finite_differences() {
        let h = 1e-4;
        let heading = Heading::Velocity;
        let at = |t: f64| {
            let (v, a, j) = motion(t);
            heading.at(t, &v, &a, &j)
        };
        for k in 0..60 {
            let t = 0.21 * f64::from(k);
            let (now, plus, minus) = (at(t), at(t + h), at(t - h));
            let fd_dot = wrap(plus.psi - minus.psi) / (2.0 * h);
            let fd_ddot = (plus.psi_dot - minus.psi_dot) / (2.0 * h);
            assert!((fd_dot - now.psi_dot).abs() < 1e-6 * (1.0 + now.psi_dot.abs()));
            assert!((fd_ddot - now.psi_ddot).abs() < 1e-6 * (1.0 + now.psi_ddot.abs()));
        }
    }

    #[test]
    fn velocity_heading_points_along_horizontal_velocity() {
        let v = Vec3::new(-1.0, 1.0, 5.0);
        let jet = Heading::Velocity.at(0.0, &v, &Vec3::zeros(), &Vec3::zeros());
        assert!((jet.psi - 0.75 * std::f64::consts::PI).abs() < 1e-15);
        assert_eq!(jet.psi_dot, 0.0);
    }

    #[test]
    fn velocity_heading_falls_back_to_zero_below_min_speed() {
        let v = Vec3::new(0.0, 0.9 * MIN_HEADING_SPEED, 3.0);
        let a = Vec3::new(1.0, 0.0, 0.0);
        let jet = Heading::Velocity.at(0.0, &v, &a, &a);
        assert_eq!(jet, HeadingJet::default());
    }

    #[test]
    fn rate_heading_is_linear_in_time() {
        let jet = Heading::Rate { psi0: 0.5, rate: -0.2 }.at(10.0, &Vec3::zeros(), &Vec3::zeros(), &Vec3::zeros());
        assert!((jet.psi - -1.5).abs() < 1e-15);
        assert_eq!(jet.psi_dot, -0.2);
        assert_eq!(jet.psi_ddot, 0.0);
    }
}
