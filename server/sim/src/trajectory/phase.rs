//! Phase laws `theta(t)` and the chain rule that re-times a geometric path `f(theta)` by them
//! (docs/reference-choices.md, Speed ramp and the chain rule).
//!
//! A closed path is written once as a function of its phase; how fast it is flown is a separate
//! choice (constant rate, or the speed ramp of P Fig. 6–7). Keeping the two apart means every
//! path only needs its derivatives with respect to the phase.

use serde::{Deserialize, Serialize};

use super::spec::{TrajectoryError, within};
use crate::frames::Vec3;
use crate::scenario::bounds as b;

/// Sense of travel along a closed path: the sign of the phase rate.
///
/// For a circle, `Ccw` is counter-clockwise seen from the side the plane's normal `u x w` points
/// to (from above for [`Plane::Horizontal`](super::Plane::Horizontal)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Counter-clockwise: the phase increases.
    #[default]
    Ccw,
    /// Clockwise: the phase decreases.
    Cw,
}

impl Direction {
    /// `+1` or `-1`, the factor on the phase rate.
    #[inline]
    pub(crate) fn sign(self) -> f64 {
        match self {
            Direction::Ccw => 1.0,
            Direction::Cw => -1.0,
        }
    }
}

/// A point of a path and its first four derivatives with respect to one parameter:
/// `d[0] = f`, `d[n] = d^n f / dparam^n`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Jet(pub(crate) [Vec3; 5]);

/// The phase and its first four time derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct PhaseJet {
    /// theta, rad.
    pub(crate) theta: f64,
    /// theta', rad/s.
    pub(crate) d1: f64,
    /// theta'', rad/s^2.
    pub(crate) d2: f64,
    /// theta''', rad/s^3.
    pub(crate) d3: f64,
    /// theta'''', rad/s^4.
    pub(crate) d4: f64,
}

/// How the phase advances with time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PhaseLaw {
    /// `theta = theta0 + rate t` for every `t`, negative times included.
    Constant {
        /// Phase at t = 0, rad.
        theta0: f64,
        /// Signed phase rate, rad/s.
        rate: f64,
    },
    /// The phase rate grows linearly from 0 at t = 0 to `rate_max` at t = `duration`, then
    /// stays there (P Fig. 6–7). Before t = 0 the phase holds at `theta0`.
    ///
    /// The phase acceleration jumps from `rate_max / duration` to 0 at both ends of the ramp,
    /// so the path's tangential acceleration is discontinuous there (as in the paper's ramp).
    Ramp {
        /// Phase at t = 0, rad.
        theta0: f64,
        /// Signed final phase rate, rad/s.
        rate_max: f64,
        /// Ramp duration, s (> 0).
        duration: f64,
    },
}

impl PhaseLaw {
    /// theta(t) and its derivatives up to the fourth.
    #[inline]
    pub(crate) fn at(&self, t: f64) -> PhaseJet {
        match *self {
            PhaseLaw::Constant { theta0, rate } => {
                PhaseJet { theta: theta0 + rate * t, d1: rate, ..PhaseJet::default() }
            }
            PhaseLaw::Ramp { theta0, rate_max, duration } => {
                if t <= 0.0 {
                    PhaseJet { theta: theta0, ..PhaseJet::default() }
                } else if t < duration {
                    // theta'' = k constant, so theta' = k t and theta = theta0 + k t^2 / 2.
                    let k = rate_max / duration;
                    PhaseJet { theta: theta0 + 0.5 * k * t * t, d1: k * t, d2: k, ..PhaseJet::default() }
                } else {
                    // Continues the ramp's phase at t = duration with the final rate.
                    PhaseJet {
                        theta: theta0 + 0.5 * rate_max * duration + rate_max * (t - duration),
                        d1: rate_max,
                        ..PhaseJet::default()
                    }
                }
            }
        }
    }

    /// The time one full turn of phase (2 pi) takes, for a constant non-zero rate; `None`
    /// otherwise (a ramp never repeats exactly).
    pub(crate) fn period(&self) -> Option<f64> {
        match *self {
            PhaseLaw::Constant { rate, .. } if rate != 0.0 => Some(std::f64::consts::TAU / rate.abs()),
            _ => None,
        }
    }
}

/// A linear speed ramp from 0 (P Fig. 6–7: 0 to 5 m/s in 30 s, the defaults): the `ramp` key
/// of the closed paths, checked and turned into a phase law by `phase_law`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RampSpec {
    /// Speed reached at the end of the ramp, m/s (> 0); for the lemniscate, its maximum speed
    /// along the path.
    pub max_speed: f64,
    /// Ramp duration, s (> 0). The speed holds at `max_speed` afterwards.
    pub duration: f64,
}

impl Default for RampSpec {
    fn default() -> Self {
        Self { max_speed: 5.0, duration: 30.0 }
    }
}

/// Default constant speed for the circle and the lemniscate, m/s (P §VII-B).
pub(crate) const DEFAULT_SPEED: f64 = 4.0;

/// The phase law for a constant `speed` or a `ramp` (the keys of the same names in a closed
/// path's spec), where `rate_per_speed` converts a speed (m/s) into a signed phase rate
/// (rad/s).
pub(super) fn phase_law(
    speed: Option<f64>,
    ramp: Option<RampSpec>,
    theta0: f64,
    rate_per_speed: f64,
) -> Result<PhaseLaw, TrajectoryError> {
    match (speed, ramp) {
        (Some(_), Some(_)) => Err(TrajectoryError::Conflict {
            first: "trajectory.speed",
            second: "trajectory.ramp",
            hint: "give a constant speed or a ramp, not both",
        }),
        (speed, None) => {
            let speed = within(&b::SPEED, speed.unwrap_or(DEFAULT_SPEED))?;
            Ok(PhaseLaw::Constant { theta0, rate: speed * rate_per_speed })
        }
        (None, Some(ramp)) => {
            let max_speed = within(&b::RAMP_MAX_SPEED, ramp.max_speed)?;
            let duration = within(&b::RAMP_DURATION, ramp.duration)?;
            Ok(PhaseLaw::Ramp { theta0, rate_max: max_speed * rate_per_speed, duration })
        }
    }
}

/// Time derivatives of `f(theta(t))` from the phase derivatives `f_theta` and `theta(t)`'s
/// (chain rule, docs/reference-choices.md, Speed ramp and the chain rule):
///
/// - `f'    = f_1 th'`
/// - `f''   = f_2 th'^2 + f_1 th''`
/// - `f'''  = f_3 th'^3 + 3 f_2 th' th'' + f_1 th'''`
/// - `f'''' = f_4 th'^4 + 6 f_3 th'^2 th'' + f_2 (3 th''^2 + 4 th' th''') + f_1 th''''`
#[inline]
pub(crate) fn retime(f: &Jet, th: &PhaseJet) -> Jet {
    let [f0, f1, f2, f3, f4] = f.0;
    let (w1, w2, w3, w4) = (th.d1, th.d2, th.d3, th.d4);
    let w1_2 = w1 * w1;
    Jet([
        f0,
        f1 * w1,
        f2 * w1_2 + f1 * w2,
        f3 * (w1_2 * w1) + f2 * (3.0 * w1 * w2) + f1 * w3,
        f4 * (w1_2 * w1_2) + f3 * (6.0 * w1_2 * w2) + f2 * (3.0 * w2 * w2 + 4.0 * w1 * w3) + f1 * w4,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f(theta) = (theta^4, 0, 0) has f_theta... = (4 th^3, 12 th^2, 24 th, 24); with
    /// theta(t) = t^2 (th' = 2t, th'' = 2, th''' = 0) f(t) = t^8, whose derivatives are known.
    #[test]
    fn retime_reproduces_derivatives_of_a_polynomial_composition() {
        let t: f64 = 0.7;
        let th = t * t;
        let f = Jet([
            Vec3::new(th.powi(4), 0.0, 0.0),
            Vec3::new(4.0 * th.powi(3), 0.0, 0.0),
            Vec3::new(12.0 * th.powi(2), 0.0, 0.0),
            Vec3::new(24.0 * th, 0.0, 0.0),
            Vec3::new(24.0, 0.0, 0.0),
        ]);
        let phase = PhaseJet { theta: th, d1: 2.0 * t, d2: 2.0, d3: 0.0, d4: 0.0 };
        let g = retime(&f, &phase);
        let expected = [t.powi(8), 8.0 * t.powi(7), 56.0 * t.powi(6), 336.0 * t.powi(5), 1680.0 * t.powi(4)];
        for (n, e) in expected.iter().enumerate() {
            assert!((g.0[n].x - e).abs() < 1e-12 * (1.0 + e.abs()), "order {n}");
        }
    }

    /// Same check with non-zero th''' and th'''': theta(t) = t^4, f(theta) = theta^2 (so
    /// f(t) = t^8 again).
    #[test]
    fn retime_uses_third_and_fourth_phase_derivatives() {
        let t: f64 = 1.3;
        let th = t.powi(4);
        let f = Jet([
            Vec3::new(th * th, 0.0, 0.0),
            Vec3::new(2.0 * th, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::zeros(),
            Vec3::zeros(),
        ]);
        let phase = PhaseJet { theta: th, d1: 4.0 * t.powi(3), d2: 12.0 * t * t, d3: 24.0 * t, d4: 24.0 };
        let g = retime(&f, &phase);
        let expected = [t.powi(8), 8.0 * t.powi(7), 56.0 * t.powi(6), 336.0 * t.powi(5), 1680.0 * t.powi(4)];
        for (n, e) in expected.iter().enumerate() {
            assert!((g.0[n].x - e).abs() < 1e-10 * (1.0 + e.abs()), "order {n}");
        }
    }

    #[test]
    fn ramp_rate_is_linear_then_constant_and_phase_is_continuous_at_the_end() {
        let law = PhaseLaw::Ramp { theta0: 0.3, rate_max: 2.0, duration: 10.0 };
        assert_eq!(law.at(-1.0).theta, 0.3);
        assert_eq!(law.at(-1.0).d1, 0.0);
        assert!((law.at(5.0).d1 - 1.0).abs() < 1e-15);
        assert!((law.at(12.0).d1 - 2.0).abs() < 1e-15);
        let before = law.at(10.0 - 1e-9).theta;
        let after = law.at(10.0).theta;
        assert!((before - after).abs() < 1e-8);
        assert_eq!(law.period(), None);
    }

    #[test]
    fn constant_law_period_is_one_turn_and_none_at_zero_rate() {
        let law = PhaseLaw::Constant { theta0: 0.0, rate: -2.0 };
        let period = law.period().unwrap_or(f64::NAN);
        assert!((period - std::f64::consts::PI).abs() < 1e-15);
        let still = PhaseLaw::Constant { theta0: 0.0, rate: 0.0 };
        assert_eq!(still.period(), None);
    }
}
