//! A random smooth trajectory for RL training: per axis, a sum of sinusoids about a centre,
//! drawn from a seeded RNG and scaled to guaranteed speed and acceleration bounds; and
//! `kind = "random"`, the spec it is drawn from.
//!
//! Reproducibility: the draw uses `ChaCha8Rng::seed_from_u64(seed)` and a fixed draw order
//! (axis x, y, z; per axis term by term: period, amplitude weight, phase), so the same seed and
//! the same parameters give the identical trajectory on every platform, for as long as the `rand`
//! / `rand_chacha` versions (0.9) keep their value stability.
//!
//! Samples take the terms' sines two at a time (`sine_pair.rs`), not from libm: sampling is
//! most of a random trajectory's cost in training (two jets and three look-aheads every
//! control step), and a pair costs a fraction of two libm calls. Its values are within 2 eps of
//! libm's (`sine_pair.rs`), and a sample's derivatives within 1e-13 of the sum taken with
//! libm's (`jet_matches_the_libm_sum`).

use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use wide::f64x2;

use super::phase::Jet;
use super::sine_pair;
use super::spec::{CENTER_KEYS, TrajectoryError, default_center, point, within};
use crate::frames::Vec3;
use crate::scenario::bounds as b;

/// Largest accepted `trajectory.terms`: far more than a smooth training signal needs, and it
/// bounds the per-sample cost.
pub const MAX_RANDOM_TERMS: usize = 64;

/// The parameters of a draw, already validated (see [`RandomSpec::validate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RandomParams {
    /// Centre the sinusoids oscillate about, m.
    pub(crate) center: Vec3,
    /// Half-widths of the box the position stays in, per axis, m (>= 0).
    pub(crate) extent: [f64; 3],
    /// Sinusoids per axis (>= 1).
    pub(crate) terms: usize,
    /// Shortest period, s (> 0).
    pub(crate) min_period: f64,
    /// Longest period, s (>= `min_period`).
    pub(crate) max_period: f64,
    /// Speed bound, m/s (> 0).
    pub(crate) v_max: f64,
    /// Acceleration bound, m/s^2 (> 0).
    pub(crate) a_max: f64,
}

/// One term `A sin(omega t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SineTerm {
    amplitude: f64,
    omega: f64,
    phase: f64,
}

/// Heap bytes of one term, for the cost of a scenario's envs.
pub(crate) const TERM_BYTES: usize = std::mem::size_of::<SineTerm>();

/// `p_i(t) = c_i + sum_k A_ik sin(omega_ik t + phase_ik)` for each axis `i`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RandomSines {
    center: Vec3,
    /// Axis x's terms, then y's, then z's, in the order drawn: one list, so that a pair of
    /// terms shares a register across an axis's end too.
    terms: Vec<SineTerm>,
    /// Terms per axis (>= 1).
    per_axis: usize,
}

/// Amplitude weights are drawn from this range rather than from 0 so that no term is
/// negligibly small and the normalisation by their sum is well conditioned.
const MIN_WEIGHT: f64 = 0.1;

impl RandomSines {
    /// Draws a trajectory from `seed`.
    ///
    /// Per axis, the amplitudes are weights normalised to sum to the axis extent, so
    /// `|p_i - c_i| <= extent_i` always. Then every amplitude is multiplied by one common factor
    /// `<= 1` so that the guaranteed bounds
    /// `sqrt(sum_i (sum_k A_ik w_ik)^2) <= v_max` and `sqrt(sum_i (sum_k A_ik w_ik^2)^2) <= a_max`
    /// hold (conservative: the terms rarely peak together, but the bounds can never be broken).
    pub(crate) fn draw(params: &RandomParams, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut terms = Vec::with_capacity(3 * params.terms);
        for extent in params.extent {
            let first = terms.len();
            for _ in 0..params.terms {
                let period = rng.random_range(params.min_period..=params.max_period);
                let weight = rng.random_range(MIN_WEIGHT..=1.0);
                let phase = rng.random_range(0.0..TAU);
                terms.push(SineTerm { amplitude: weight, omega: TAU / period, phase });
            }
            let total: f64 = terms[first..].iter().map(|term| term.amplitude).sum();
            for term in &mut terms[first..] {
                term.amplitude *= extent / total;
            }
        }
        let mut sines = Self { center: params.center, terms, per_axis: params.terms };
        let (v_bound, a_bound) = (sines.speed_bound(), sines.acceleration_bound());
        let mut scale: f64 = 1.0;
        if v_bound > params.v_max {
            scale = scale.min(params.v_max / v_bound);
        }
        if a_bound > params.a_max {
            scale = scale.min(params.a_max / a_bound);
        }
        for term in &mut sines.terms {
            term.amplitude *= scale;
        }
        sines
    }

    /// `sqrt(sum_i (sum_k |A_ik| w_ik^order)^2)`, an upper bound on the norm of the
    /// `order`-th derivative.
    fn derivative_bound(&self, order: i32) -> f64 {
        self.axes()
            .map(|terms| terms.iter().map(|term| term.amplitude.abs() * term.omega.powi(order)).sum::<f64>().powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// Each axis's terms.
    fn axes(&self) -> std::slice::Chunks<'_, SineTerm> {
        self.terms.chunks(self.per_axis)
    }

    /// Guaranteed upper bound on the speed, m/s.
    pub(crate) fn speed_bound(&self) -> f64 {
        self.derivative_bound(1)
    }

    /// Guaranteed upper bound on the acceleration norm, m/s^2.
    pub(crate) fn acceleration_bound(&self) -> f64 {
        self.derivative_bound(2)
    }

    /// Calls `f(axis, term, sin, cos)` with the sine and cosine of every term's phase
    /// `omega t + phase` at `t`, in order; they are computed two terms at a time.
    #[inline]
    fn each_phase(&self, t: f64, mut f: impl FnMut(usize, &SineTerm, f64, f64)) {
        let (mut axis, mut left) = (0, self.per_axis);
        let mut visit = |term: &SineTerm, s, c| {
            f(axis, term, s, c);
            left -= 1;
            if left == 0 {
                (axis, left) = (axis + 1, self.per_axis);
            }
        };
        let mut pairs = self.terms.chunks_exact(2);
        for pair in &mut pairs {
            let (s, c) = phases(pair[0], pair[1], t);
            visit(&pair[0], s[0], c[0]);
            visit(&pair[1], s[1], c[1]);
        }
        if let [last] = pairs.remainder() {
            let (s, c) = phases(*last, *last, t);
            visit(last, s[0], c[0]);
        }
    }

    /// The position at `t`: `jet(t)`'s first entry, by the same operations in the same order.
    #[inline]
    pub(crate) fn position(&self, t: f64) -> Vec3 {
        let mut p = self.center;
        self.each_phase(t, |i, term, s, _| p[i] += term.amplitude * s);
        p
    }

    /// Position and its time derivatives up to snap at `t`.
    #[inline]
    pub(crate) fn jet(&self, t: f64) -> Jet {
        let mut jet = Jet::default();
        jet.0[0] = self.center;
        self.each_phase(t, |i, term, s, c| {
            let w = term.omega;
            let a1 = term.amplitude * w;
            let a2 = a1 * w;
            let a3 = a2 * w;
            let a4 = a3 * w;
            // d/dt sin = cos, cos -> -sin: the four derivatives are s, c, -s, -c rotated.
            jet.0[0][i] += term.amplitude * s;
            jet.0[1][i] += a1 * c;
            jet.0[2][i] -= a2 * s;
            jet.0[3][i] -= a3 * c;
            jet.0[4][i] += a4 * s;
        });
        jet
    }
}

/// The sines and cosines of two terms' phases at `t`; each phase is `omega * t + phase` in
/// f64, rounded as the scalar expression would be.
#[inline]
fn phases(a: SineTerm, b: SineTerm, t: f64) -> ([f64; 2], [f64; 2]) {
    let theta = f64x2::new([a.omega, b.omega]) * f64x2::splat(t) + f64x2::new([a.phase, b.phase]);
    let (s, c) = sine_pair::sin_cos(theta);
    (s.to_array(), c.to_array())
}

/// `kind = "random"`: per axis a sum of `terms` sinusoids about `center`, drawn from `seed`.
///
/// The same seed with the same spec always gives the identical trajectory. The position stays
/// in the box `center +- extent`, and the speed and acceleration never exceed `v_max` and
/// `a_max` (amplitudes are scaled down together until guaranteed bounds hold).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomSpec {
    /// Centre, m (default `[0, 0, 2]`).
    pub center: [f64; 3],
    /// Half-widths of the box per axis, m (>= 0, default `[1.5, 1.5, 0.5]`).
    pub extent: [f64; 3],
    /// Sinusoids per axis (1 ..= [`MAX_RANDOM_TERMS`], default 3).
    #[serde(deserialize_with = "terms")]
    pub terms: usize,
    /// Shortest period, s (> 0, default 2).
    pub min_period: f64,
    /// Longest period, s (>= `min_period`, default 10).
    pub max_period: f64,
    /// Speed bound, m/s (> 0, default 4).
    pub v_max: f64,
    /// Acceleration bound, m/s^2 (> 0, default 6).
    pub a_max: f64,
    /// RNG seed (default 0); [`PathSpec::build_with_seed`](super::PathSpec::build_with_seed)
    /// overrides it.
    pub seed: u64,
}

/// Decodes `terms` from any TOML integer, so that a negative one is refused with the key's
/// range (serde's own error says only `expected usize`; it was written when that error did not
/// name the key either). The range is checked later, with the other values.
fn terms<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let n = i64::deserialize(d)?;
    usize::try_from(n)
        .map_err(|_| serde::de::Error::custom(format!("`{}` = {n}: {}", b::TERMS.key, b::TERMS.allowed())))
}

impl Default for RandomSpec {
    fn default() -> Self {
        Self {
            center: default_center(),
            extent: [1.5, 1.5, 0.5],
            terms: 3,
            min_period: 2.0,
            max_period: 10.0,
            v_max: 4.0,
            a_max: 6.0,
            seed: 0,
        }
    }
}

impl RandomSpec {
    /// Checks every field and draws the trajectory from `seed` (in place of `self.seed`).
    pub(crate) fn build(&self, seed: u64) -> Result<RandomSines, TrajectoryError> {
        Ok(RandomSines::draw(&self.validate()?, seed))
    }

    /// Checks every field and returns the draw's parameters.
    fn validate(&self) -> Result<RandomParams, TrajectoryError> {
        const EXTENT_KEYS: [&str; 3] = ["trajectory.extent[0]", "trajectory.extent[1]", "trajectory.extent[2]"];
        let center = point(&CENTER_KEYS, &b::CENTER, self.center)?;
        point(&EXTENT_KEYS, &b::EXTENT, self.extent)?;
        // The bound's top is MAX_RANDOM_TERMS: each term is evaluated per axis at every sample.
        within(&b::TERMS, self.terms as f64)?;
        let min_period = within(&b::MIN_PERIOD, self.min_period)?;
        let max_period = within(&b::MAX_PERIOD, self.max_period)?;
        if min_period > max_period {
            return Err(TrajectoryError::InvalidValue {
                key: "trajectory.min_period",
                value: min_period,
                allowed: format!("must be <= trajectory.max_period ({max_period})"),
            });
        }
        Ok(RandomParams {
            center,
            extent: self.extent,
            terms: self.terms,
            min_period,
            max_period,
            v_max: within(&b::V_MAX, self.v_max)?,
            a_max: within(&b::A_MAX, self.a_max)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> RandomParams {
        RandomParams {
            center: Vec3::new(0.0, 0.0, 2.0),
            extent: [1.5, 1.5, 0.5],
            terms: 3,
            min_period: 2.0,
            max_period: 8.0,
            v_max: 3.0,
            a_max: 4.0,
        }
    }

    #[test]
    fn random_same_seed_gives_identical_samples() {
        let (a, b) = (RandomSines::draw(&params(), 42), RandomSines::draw(&params(), 42));
        assert_eq!(a, b);
        for k in 0..100 {
            let t = 0.173 * f64::from(k);
            assert_eq!(a.jet(t), b.jet(t));
        }
    }

    #[test]
    fn random_different_seeds_give_different_samples() {
        let (a, b) = (RandomSines::draw(&params(), 1), RandomSines::draw(&params(), 2));
        let differs = (0..100).any(|k| {
            let t = 0.173 * f64::from(k);
            (a.jet(t).0[0] - b.jet(t).0[0]).norm() > 1e-3
        });
        assert!(differs);
    }

    #[test]
    fn random_respects_speed_acceleration_and_box_bounds_over_60_s() {
        for seed in 0..20 {
            let p = params();
            let sines = RandomSines::draw(&p, seed);
            assert!(sines.speed_bound() <= p.v_max * (1.0 + 1e-12));
            assert!(sines.acceleration_bound() <= p.a_max * (1.0 + 1e-12));
            for k in 0..=60_000 {
                let t = 1e-3 * f64::from(k);
                let jet = sines.jet(t);
                assert!(jet.0[1].norm() <= p.v_max * (1.0 + 1e-12), "seed {seed} t {t}");
                assert!(jet.0[2].norm() <= p.a_max * (1.0 + 1e-12), "seed {seed} t {t}");
                for i in 0..3 {
                    let offset = (jet.0[0][i] - p.center[i]).abs();
                    assert!(offset <= p.extent[i] + 1e-12, "seed {seed} axis {i}");
                }
            }
        }
    }

    #[test]
    fn random_loose_bounds_leave_amplitudes_filling_the_box() {
        let p = RandomParams { v_max: 1e3, a_max: 1e3, ..params() };
        let sines = RandomSines::draw(&p, 7);
        for (terms, extent) in sines.axes().zip(p.extent) {
            let total: f64 = terms.iter().map(|term| term.amplitude).sum();
            assert!((total - extent).abs() < 1e-12);
        }
    }

    #[test]
    fn random_time_derivatives_match_finite_differences() {
        let sines = RandomSines::draw(&params(), 3);
        let h = 1e-4;
        for k in 0..50 {
            let t = 0.61 * f64::from(k);
            let jet = sines.jet(t);
            let (plus, minus) = (sines.jet(t + h), sines.jet(t - h));
            for n in 0..4 {
                let fd = (plus.0[n] - minus.0[n]) / (2.0 * h);
                let err = (fd - jet.0[n + 1]).norm();
                assert!(err < 1e-6 * (1.0 + jet.0[n + 1].norm()), "order {}", n + 1);
            }
        }
    }

    /// The observation's look-aheads take `position`, the controller `jet`: a policy must see
    /// the very reference the flight flies, so they agree bit for bit (seeds, times over a
    /// long episode and negative ones, where sines and the phase grow large).
    #[test]
    fn position_is_the_jets_position_bit_for_bit() {
        for seed in 0..20 {
            let sines = RandomSines::draw(&params(), seed);
            for k in -200..2000 {
                let t = 0.0173 * f64::from(k) + 1e-3 * seed as f64;
                assert_eq!(sines.position(t), sines.jet(t).0[0], "seed {seed}, t = {t}");
            }
        }
    }

    /// Every derivative of a sample, against the sum taken with libm's sines: the pair changes
    /// a sample by rounding only.
    #[test]
    fn jet_matches_the_libm_sum() {
        for seed in 0..5 {
            let sines = RandomSines::draw(&params(), seed);
            for k in 0..2000 {
                let t = 0.0113 * f64::from(k);
                let mut want = Jet::default();
                want.0[0] = sines.center;
                for (axis, terms) in sines.axes().enumerate() {
                    for term in terms {
                        let (s, c) = (term.omega * t + term.phase).sin_cos();
                        let signed = [s, c, -s, -c, s];
                        for (n, v) in signed.into_iter().enumerate() {
                            want.0[n][axis] += term.amplitude * term.omega.powi(n as i32) * v;
                        }
                    }
                }
                let got = sines.jet(t);
                for n in 0..5 {
                    assert!(
                        (got.0[n] - want.0[n]).norm() <= 1e-13 * (1.0 + want.0[n].norm()),
                        "seed {seed} t {t} order {n}"
                    );
                }
            }
        }
    }

    #[test]
    fn random_zero_extent_axis_stays_at_centre() {
        let p = RandomParams { extent: [1.0, 1.0, 0.0], ..params() };
        let sines = RandomSines::draw(&p, 5);
        for k in 0..100 {
            let jet = sines.jet(0.3 * f64::from(k));
            assert_eq!(jet.0[0].z, 2.0);
            assert_eq!(jet.0[1].z, 0.0);
        }
    }
}
