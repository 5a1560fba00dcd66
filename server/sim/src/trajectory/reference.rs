//! The built, ready-to-sample reference: a path, how fast it is flown, and the heading.

use super::circle::Circle;
use super::flat_output::FlatOutput;
use super::heading::Heading;
use super::hover::Hover;
use super::lemniscate::Lemniscate;
use super::phase::{Jet, PhaseLaw, retime};
use super::random::RandomSines;
use crate::frames::Vec3;

/// A reference trajectory of the flat outputs, built from a
/// [`PathSpec`](super::PathSpec) and a [`HeadingSpec`](super::HeadingSpec).
///
/// Sampling is allocation-free and dispatches by `match` on a closed set of paths, so it is
/// cheap enough for every control step of many environments.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    motion: Motion,
    heading: Heading,
}

/// The position part of a reference.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Motion {
    /// A fixed point.
    Hover(Hover),
    /// A circle flown with a phase law.
    Circle(Circle, PhaseLaw),
    /// A lemniscate flown with a phase law.
    Lemniscate(Lemniscate, PhaseLaw),
    /// A random sum of sinusoids, already a function of time.
    Random(RandomSines),
}

impl Reference {
    /// Assembles a reference from validated parts.
    pub(crate) fn new(motion: Motion, heading: Heading) -> Self {
        Self { motion, heading }
    }

    /// Hover at `position` (m) with the constant heading `psi` (rad).
    pub fn hover(position: Vec3, psi: f64) -> Self {
        Self::new(Motion::Hover(Hover::new(position)), Heading::Constant { psi })
    }

    /// The flat outputs at time `t` (s): position up to snap and heading up to its second
    /// derivative.
    #[inline]
    pub fn sample(&self, t: f64) -> FlatOutput {
        let Jet([p, v, a, j, s]) = match &self.motion {
            Motion::Hover(hover) => hover.jet(),
            Motion::Circle(circle, law) => {
                let phase = law.at(t);
                retime(&circle.jet(phase.theta), &phase)
            }
            Motion::Lemniscate(curve, law) => {
                let phase = law.at(t);
                retime(&curve.jet(phase.theta), &phase)
            }
            Motion::Random(sines) => sines.jet(t),
        };
        let heading = self.heading.at(t, &v, &a, &j);
        FlatOutput { p, v, a, j, s, psi: heading.psi, psi_dot: heading.psi_dot, psi_ddot: heading.psi_ddot }
    }

    /// The position at time `t` (s), m: `sample(t).p` bit for bit, without the derivatives
    /// and the heading where the path allows (the observation's look-aheads need no more).
    #[inline]
    pub fn position(&self, t: f64) -> Vec3 {
        match &self.motion {
            Motion::Random(sines) => sines.position(t),
            Motion::Circle(circle, law) => circle.point(law.at(t).theta),
            Motion::Lemniscate(curve, law) => curve.point(law.at(t).theta),
            Motion::Hover(_) => self.sample(t).p,
        }
    }

    /// The duration of one loop (s) for a circle or lemniscate flown at constant speed; `None`
    /// for hover, speed ramps and random trajectories, which do not repeat.
    ///
    /// A heading of kind `rate` is not taken into account: the position repeats, the heading
    /// in general does not.
    pub fn period(&self) -> Option<f64> {
        match &self.motion {
            // Both curves close after 2 pi of phase (the lemniscate's x = a cos(phi) sets it).
            Motion::Circle(_, law) | Motion::Lemniscate(_, law) => law.period(),
            Motion::Hover(_) | Motion::Random(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{PI, SQRT_2, TAU};

    use proptest::prelude::*;

    use super::super::{CircleSpec, Direction, HeadingSpec, LemniscateSpec, PathSpec, Plane, RampSpec, RandomSpec};
    use super::*;

    const H: f64 = 1e-4;

    fn wrap(angle: f64) -> f64 {
        (angle + PI).rem_euclid(TAU) - PI
    }

    fn build(path: PathSpec, heading: HeadingSpec) -> Reference {
        match path.build(&heading) {
            Ok(reference) => reference,
            Err(err) => panic!("spec should build: {err}"),
        }
    }

    fn circle(plane: Plane, direction: Direction) -> PathSpec {
        PathSpec::Circle(CircleSpec {
            center: [0.5, -1.0, 2.0],
            radius: 1.8,
            speed: Some(4.0),
            plane,
            tilt: None,
            tilt_axis: None,
            direction,
            phase: 0.4,
            ramp: None,
        })
    }

    /// The 4 m/s circle of `circle` in the horizontal plane tilted by `tilt` about the axis
    /// at `azimuth`.
    fn tilted_circle(tilt: f64, azimuth: f64, direction: Direction) -> PathSpec {
        match circle(Plane::Horizontal, direction) {
            PathSpec::Circle(spec) => {
                PathSpec::Circle(CircleSpec { tilt: Some(tilt), tilt_axis: Some(azimuth), ..spec })
            }
            other => other,
        }
    }

    fn ramped(path: PathSpec) -> PathSpec {
        let ramp = Some(RampSpec { max_speed: 5.0, duration: 30.0 });
        match path {
            PathSpec::Circle(spec) => PathSpec::Circle(CircleSpec { speed: None, ramp, ..spec }),
            PathSpec::Lemniscate(spec) => PathSpec::Lemniscate(LemniscateSpec { speed: None, ramp, ..spec }),
            other => other,
        }
    }

    fn close(fd: &Vec3, analytic: &Vec3, tol: f64) -> bool {
        (fd - analytic).norm() <= tol * (1.0 + analytic.norm())
    }

    /// Central differences of every derivative against the next one, at each `t`.
    fn assert_derivatives_match(reference: &Reference, times: impl Iterator<Item = f64>) {
        assert_derivatives_match_within(reference, times, 1e-6);
    }

    /// As `assert_derivatives_match`, with relative tolerance `tol`.
    fn assert_derivatives_match_within(reference: &Reference, times: impl Iterator<Item = f64>, tol: f64) {
        let mut checked = 0;
        for t in times {
            let (now, plus, minus) = (reference.sample(t), reference.sample(t + H), reference.sample(t - H));
            let d = |f: fn(&FlatOutput) -> Vec3| (f(&plus) - f(&minus)) / (2.0 * H);
            assert!(close(&d(|o| o.p), &now.v, tol), "v at t = {t}");
            assert!(close(&d(|o| o.v), &now.a, tol), "a at t = {t}");
            assert!(close(&d(|o| o.a), &now.j, tol), "j at t = {t}");
            assert!(close(&d(|o| o.j), &now.s, tol), "s at t = {t}");
            let psi_dot = wrap(plus.psi - minus.psi) / (2.0 * H);
            let psi_ddot = (plus.psi_dot - minus.psi_dot) / (2.0 * H);
            assert!(
                (psi_dot - now.psi_dot).abs() <= tol * (1.0 + now.psi_dot.abs()),
                "psi_dot at t = {t}: fd {psi_dot} analytic {}",
                now.psi_dot
            );
            assert!(
                (psi_ddot - now.psi_ddot).abs() <= tol * (1.0 + now.psi_ddot.abs()),
                "psi_ddot at t = {t}: fd {psi_ddot} analytic {}",
                now.psi_ddot
            );
            checked += 1;
        }
        assert!(checked > 0);
    }

    fn times(start: f64, end: f64, count: u32) -> impl Iterator<Item = f64> {
        (0..count).map(move |k| start + (end - start) * f64::from(k) / f64::from(count))
    }

    fn all_headings() -> [HeadingSpec; 3] {
        [HeadingSpec::Constant { psi: 0.3 }, HeadingSpec::Rate { psi0: -1.0, rate: 0.7 }, HeadingSpec::Velocity {}]
    }

    #[test]
    fn circle_derivatives_match_finite_differences_in_every_plane_and_direction() {
        for direction in [Direction::Ccw, Direction::Cw] {
            let planes = [Plane::Horizontal, Plane::VerticalXz, Plane::VerticalYz].map(|p| circle(p, direction));
            let tilted = [tilted_circle(0.7, 0.3, direction), tilted_circle(2.2, -1.9, direction)];
            for path in planes.into_iter().chain(tilted) {
                let reference = build(path, HeadingSpec::default());
                assert_derivatives_match(&reference, times(-1.0, 5.0, 97));
            }
        }
    }

    #[test]
    fn lemniscate_derivatives_match_finite_differences() {
        let spec = PathSpec::Lemniscate(LemniscateSpec { center: [1.0, 2.0, 1.5], ..LemniscateSpec::default() });
        let reference = build(spec, HeadingSpec::default());
        assert_derivatives_match(&reference, times(-1.0, 6.0, 113));
    }

    #[test]
    fn circle_ramp_derivatives_match_finite_differences_during_and_after_the_ramp() {
        for direction in [Direction::Ccw, Direction::Cw] {
            let reference = build(ramped(circle(Plane::Horizontal, direction)), HeadingSpec::default());
            // Skip the kinks at t = 0 and t = T = 30 s, where the phase acceleration jumps.
            assert_derivatives_match(&reference, times(0.01, 29.99, 101));
            assert_derivatives_match(&reference, times(30.01, 40.0, 53));
        }
    }

    #[test]
    fn lemniscate_ramp_derivatives_match_finite_differences_during_and_after_the_ramp() {
        let reference = build(ramped(PathSpec::Lemniscate(LemniscateSpec::default())), HeadingSpec::default());
        assert_derivatives_match(&reference, times(0.01, 29.99, 101));
        assert_derivatives_match(&reference, times(30.01, 40.0, 53));
    }

    /// The look-aheads' position-only path is `sample(t).p` to the bit on every kind of path,
    /// ramps and tilts included. Catches a shortcut that rounds differently or skips the
    /// phase law.
    #[test]
    fn position_is_the_sampled_position_bit_for_bit() {
        let paths = [
            circle(Plane::VerticalYz, Direction::Cw),
            tilted_circle(0.6, 1.1, Direction::Ccw),
            ramped(circle(Plane::Horizontal, Direction::Ccw)),
            PathSpec::Lemniscate(LemniscateSpec { center: [1.0, 2.0, 1.5], ..LemniscateSpec::default() }),
            ramped(PathSpec::Lemniscate(LemniscateSpec::default())),
            PathSpec::Random(RandomSpec { seed: 3, ..RandomSpec::default() }),
            PathSpec::Hover(Default::default()),
        ];
        for path in paths {
            let reference = build(path, HeadingSpec::default());
            for t in times(-1.0, 45.0, 997) {
                assert_eq!(reference.position(t).map(f64::to_bits), reference.sample(t).p.map(f64::to_bits), "t = {t}");
            }
        }
    }

    #[test]
    fn random_derivatives_match_finite_differences() {
        for seed in [0, 1, 99] {
            let spec = PathSpec::Random(RandomSpec { seed, ..RandomSpec::default() });
            let reference = build(spec, HeadingSpec::Rate { psi0: 0.0, rate: 0.3 });
            assert_derivatives_match(&reference, times(0.0, 60.0, 211));
        }
    }

    #[test]
    fn constant_and_rate_headings_match_finite_differences_on_every_path() {
        let paths = [
            circle(Plane::VerticalXz, Direction::Cw),
            PathSpec::Lemniscate(LemniscateSpec::default()),
            PathSpec::Random(RandomSpec::default()),
            PathSpec::Hover(Default::default()),
        ];
        for path in paths {
            for heading in &all_headings()[..2] {
                let reference = build(path.clone(), heading.clone());
                assert_derivatives_match(&reference, times(0.0, 10.0, 41));
            }
        }
    }

    #[test]
    fn velocity_heading_matches_finite_differences_on_horizontal_paths() {
        let paths = [
            circle(Plane::Horizontal, Direction::Ccw),
            circle(Plane::Horizontal, Direction::Cw),
            PathSpec::Lemniscate(LemniscateSpec::default()),
            ramped(PathSpec::Lemniscate(LemniscateSpec::default())),
        ];
        for path in paths {
            let reference = build(path, HeadingSpec::Velocity {});
            assert_derivatives_match(&reference, times(0.5, 29.5, 89));
        }
    }

    #[test]
    fn velocity_heading_matches_finite_differences_on_random_paths_away_from_low_speed() {
        let reference = build(PathSpec::Random(RandomSpec::default()), HeadingSpec::Velocity {});
        // Near a zero of the horizontal velocity the heading's higher derivatives grow without
        // bound, and with them the differences' truncation error h^2 psi'''' / 6; away from
        // there they must agree (to a looser tolerance than on the smooth paths).
        let fast = times(0.0, 60.0, 401).filter(|&t| {
            let v = reference.sample(t).v;
            v.x.hypot(v.y) > 0.3
        });
        assert_derivatives_match_within(&reference, fast, 1e-5);
    }

    #[test]
    fn velocity_heading_on_ccw_horizontal_circle_leads_position_by_a_quarter_turn() {
        let reference = build(circle(Plane::Horizontal, Direction::Ccw), HeadingSpec::Velocity {});
        let out = reference.sample(0.0);
        // Phase 0.4 rad, counter-clockwise: velocity heading is 0.4 + pi/2.
        assert!((out.psi - (0.4 + PI / 2.0)).abs() < 1e-12);
        assert!((out.psi_dot - 4.0 / 1.8).abs() < 1e-12);
        assert!(out.psi_ddot.abs() < 1e-12);
    }

    #[test]
    fn hover_is_fixed_with_zero_derivatives() {
        let reference = Reference::hover(Vec3::new(1.0, 2.0, 3.0), 0.5);
        for t in [0.0, 1.0, 1e4] {
            let out = reference.sample(t);
            assert_eq!(out.p, Vec3::new(1.0, 2.0, 3.0));
            assert_eq!(out.v + out.a + out.j + out.s, Vec3::zeros());
            assert_eq!((out.psi, out.psi_dot, out.psi_ddot), (0.5, 0.0, 0.0));
        }
        assert_eq!(reference.period(), None);
    }

    #[test]
    fn paper_circle_has_speed_4_and_centripetal_acceleration_everywhere() {
        let spec = PathSpec::Circle(CircleSpec { center: [0.0, 0.0, 2.0], ..CircleSpec::default() });
        let reference = build(spec, HeadingSpec::default());
        for t in times(0.0, 10.0, 1000) {
            let out = reference.sample(t);
            assert!((out.v.norm() - 4.0).abs() < 1e-12);
            assert!((out.a.norm() - 16.0 / 1.8).abs() < 1e-12);
            assert!(((out.p - Vec3::new(0.0, 0.0, 2.0)).norm() - 1.8).abs() < 1e-12);
        }
        let period = reference.period().unwrap_or(f64::NAN);
        assert!((period - TAU * 1.8 / 4.0).abs() < 1e-12);
    }

    #[test]
    fn paper_lemniscate_has_max_speed_4_and_matches_the_paper_formula() {
        let spec =
            PathSpec::Lemniscate(LemniscateSpec { center: [0.0, 0.0, 0.0], size: 2.0, speed: Some(4.0), ramp: None });
        let reference = build(spec, HeadingSpec::default());
        let mut max_speed = 0.0_f64;
        for k in 0..=200_000 {
            let t = 10.0 * f64::from(k) / 200_000.0;
            let out = reference.sample(t);
            max_speed = max_speed.max(out.v.norm());
            let w = SQRT_2 * t;
            let expected = Vec3::new(2.0 * w.cos(), 2.0 * w.sin() * w.cos(), 0.0);
            assert!((out.p - expected).norm() < 1e-12, "t = {t}");
        }
        assert!((max_speed - 4.0).abs() < 1e-6, "max speed {max_speed}");
        let period = reference.period().unwrap_or(f64::NAN);
        assert!((period - TAU / SQRT_2).abs() < 1e-12);
        let (start, end) = (reference.sample(0.0), reference.sample(period));
        assert!((start.p - end.p).norm() < 1e-12);
        assert!((start.v - end.v).norm() < 1e-12);
    }

    #[test]
    fn ramp_speed_is_half_at_mid_ramp_and_max_from_the_end_of_the_ramp() {
        let reference = build(ramped(circle(Plane::Horizontal, Direction::Cw)), HeadingSpec::default());
        assert!(reference.sample(0.0).v.norm() < 1e-15);
        assert!((reference.sample(15.0).v.norm() - 2.5).abs() < 1e-12);
        for t in [30.0, 31.0, 100.0] {
            assert!((reference.sample(t).v.norm() - 5.0).abs() < 1e-12);
        }
        assert_eq!(reference.period(), None);
    }

    #[test]
    fn lemniscate_ramp_max_speed_is_half_at_mid_ramp_and_max_after() {
        let reference = build(ramped(PathSpec::Lemniscate(LemniscateSpec::default())), HeadingSpec::default());
        // The maximum speed at the current phase rate is a sqrt(2) |phi'|. Recover |phi'| as
        // |v| / |df/dphi|, with phi from x = a cos(phi) (centre x = 0 by default).
        let curve = Lemniscate::new(Vec3::zeros(), 2.0);
        let rate = |t: f64| {
            let out = reference.sample(t);
            let phi = (out.p.x / 2.0).clamp(-1.0, 1.0).acos();
            // |df/dphi| depends on sin^2(phi) only, so either branch of acos will do.
            out.v.norm() / curve.jet(phi).0[1].norm()
        };
        let max_speed_per_rate = 2.0 * SQRT_2;
        assert!((rate(15.0) * max_speed_per_rate - 2.5).abs() < 1e-9);
        assert!((rate(30.0) * max_speed_per_rate - 5.0).abs() < 1e-9);
        assert!((rate(45.0) * max_speed_per_rate - 5.0).abs() < 1e-9);
    }

    #[test]
    fn random_reference_is_reproducible_and_has_no_period() {
        let spec = PathSpec::Random(RandomSpec::default());
        let heading = HeadingSpec::default();
        let (a, b) = (build(spec.clone(), heading.clone()), build(spec.clone(), heading.clone()));
        assert_eq!(a, b);
        assert_eq!(a.period(), None);
        let other = match spec.build_with_seed(&heading, 12345) {
            Ok(reference) => reference,
            Err(err) => panic!("{err}"),
        };
        assert_ne!(a.sample(1.0).p, other.sample(1.0).p);
    }

    #[test]
    fn reference_is_clone_send_sync_debug() {
        fn assert_traits<T: Clone + Send + Sync + std::fmt::Debug + 'static>() {}
        assert_traits::<Reference>();
    }

    proptest! {
        #[test]
        fn circle_speed_is_radius_times_phase_rate_and_point_stays_on_circle(
            cx in -10.0..10.0_f64,
            cy in -10.0..10.0_f64,
            cz in -10.0..10.0_f64,
            radius in 0.05..20.0_f64,
            speed in 0.01..30.0_f64,
            plane_index in 0..4_usize,
            tilt in -3.2..3.2_f64,
            azimuth in -3.2..3.2_f64,
            cw in any::<bool>(),
            phase in -10.0..10.0_f64,
            ramp_duration in 0.1..60.0_f64,
            use_ramp in any::<bool>(),
            t in -5.0..100.0_f64,
        ) {
            // Index 3 is the horizontal plane tilted by `tilt` about the axis at `azimuth`.
            let plane = [Plane::Horizontal, Plane::VerticalXz, Plane::VerticalYz, Plane::Horizontal][plane_index];
            let tilted = plane_index == 3;
            let direction = if cw { Direction::Cw } else { Direction::Ccw };
            let spec = CircleSpec {
                center: [cx, cy, cz],
                radius,
                speed: (!use_ramp).then_some(speed),
                plane,
                tilt: tilted.then_some(tilt),
                tilt_axis: tilted.then_some(azimuth),
                direction,
                phase,
                ramp: use_ramp.then_some(RampSpec { max_speed: speed, duration: ramp_duration }),
            };
            let reference = build(PathSpec::Circle(spec), HeadingSpec::default());
            let out = reference.sample(t);
            let rate_max = speed / radius;
            let expected_rate = if use_ramp {
                rate_max * (t / ramp_duration).clamp(0.0, 1.0)
            } else {
                rate_max
            };
            let scale = 1.0 + radius * rate_max;
            prop_assert!((out.v.norm() - radius * expected_rate).abs() < 1e-9 * scale);
            let offset = out.p - Vec3::new(cx, cy, cz);
            prop_assert!((offset.norm() - radius).abs() < 1e-9 * (1.0 + radius));
            let (u, w) = if tilted { super::super::circle::tilted_axes(tilt, azimuth) } else { plane.axes() };
            let normal = u.cross(&w);
            prop_assert!(offset.dot(&normal).abs() < 1e-12 * (1.0 + radius));
            prop_assert!(out.v.dot(&normal).abs() < 1e-12 * scale);
            // Velocity is tangent: perpendicular to the radius.
            prop_assert!(out.v.dot(&offset).abs() < 1e-9 * scale * (1.0 + radius));
        }
    }
}
