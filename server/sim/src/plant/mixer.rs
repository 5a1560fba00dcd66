//! Thrust mixing with saturation, after Faessler, Falanga and Scaramuzza (RA-L 2017;
//! docs/reference-choices.md, Mixer):
//! roll and pitch torques are kept first, then the collective thrust, then the yaw torque.
//!
//! Rotor order and positions in the body frame (x forward, y left):
//! 0 front-left (+l_x, +l_y), 1 rear-left (-l_x, +l_y), 2 rear-right (-l_x, -l_y),
//! 3 front-right (+l_x, -l_y). Rotor i adds the yaw torque `SPIN[i] * kappa * f_i`.

use crate::frames::Vec3;
use crate::plant::lane::{Lane, Pair, V3, pair4, split4};
use crate::vehicle::VehicleParams;

/// Sign of each rotor's yaw reaction torque per unit thrust.
pub(crate) const SPIN: [f64; 4] = [1.0, -1.0, 1.0, -1.0];
pub(crate) const SIGN_X: [f64; 4] = [1.0, -1.0, -1.0, 1.0];
pub(crate) const SIGN_Y: [f64; 4] = [1.0, 1.0, -1.0, -1.0];

/// Maps collective thrust and body torque to rotor thrusts and back.
#[derive(Debug, Clone)]
pub struct Mixer {
    arm_x: f64,
    arm_y: f64,
    kappa: f64,
    f_min: f64,
    f_max: f64,
    gains: Allocation<f64>,
}

/// The allocation's column magnitudes 1 / (4 l_y), 1 / (4 l_x), 1 / (4 kappa): each rotor's
/// entry is one of them times its sign, which is the same number as dividing the sign. In
/// lanes (`lane`): one mixer's or two.
#[derive(Debug, Clone, Copy)]
struct Allocation<T> {
    roll: T,
    pitch: T,
    yaw: T,
}

impl<T: Lane> Allocation<T> {
    /// Each rotor's share of the roll and pitch torques.
    #[inline(always)]
    fn roll_pitch(&self, tau: &V3<T>) -> [T; 4] {
        std::array::from_fn(|i| T::splat(SIGN_Y[i]) * self.roll * tau.x + T::splat(-SIGN_X[i]) * self.pitch * tau.y)
    }

    /// The allocation's yaw entry of rotor `i`.
    #[inline(always)]
    fn yaw(&self, i: usize) -> T {
        T::splat(SPIN[i]) * self.yaw
    }

    /// The roll and pitch shares, the collective's share and the rotor thrusts of an
    /// allocation that touches no limit: its last line, evaluated directly.
    #[inline(always)]
    fn unsaturated(&self, thrust: T, tau: &V3<T>) -> ([T; 4], T, [T; 4]) {
        let rp = self.roll_pitch(tau);
        let base = thrust / T::splat(4.0);
        (rp, base, std::array::from_fn(|i| base + rp[i] + self.yaw(i) * tau.z))
    }
}

impl Mixer {
    /// The mixer of `vehicle`.
    pub fn new(vehicle: &VehicleParams) -> Self {
        Self {
            arm_x: vehicle.arm_x,
            arm_y: vehicle.arm_y,
            kappa: vehicle.yaw_moment_ratio,
            f_min: vehicle.rotor_thrust_min,
            f_max: vehicle.rotor_thrust_max(),
            gains: Allocation {
                roll: 1.0 / (4.0 * vehicle.arm_y),
                pitch: 1.0 / (4.0 * vehicle.arm_x),
                yaw: 1.0 / (4.0 * vehicle.yaw_moment_ratio),
            },
        }
    }

    /// Body torque and collective thrust (N) produced by rotor thrusts `f`:
    /// tau = sum r_i x f_i z_B + sum SPIN_i kappa f_i z_B.
    pub fn unmix(&self, f: &[f64; 4]) -> (f64, Vec3) {
        let mut thrust = 0.0;
        let mut tau = Vec3::zeros();
        for i in 0..4 {
            thrust += f[i];
            tau.x += SIGN_Y[i] * self.arm_y * f[i];
            tau.y -= SIGN_X[i] * self.arm_x * f[i];
            tau.z += SPIN[i] * self.kappa * f[i];
        }
        (thrust, tau)
    }

    /// Rotor thrusts within [f_min, f_max] for a collective thrust (N) and body torque (N m).
    /// Without saturation, `unmix(mix(T, tau)) == (T, tau)`.
    #[inline]
    pub fn mix(&self, thrust: f64, tau: &Vec3) -> [f64; 4] {
        let (rp, base, f) = self.gains.unsaturated(thrust, &V3::of(tau));
        if self.is_unsaturated(&rp, base, &f) { f } else { self.mix_saturating(thrust, tau) }
    }

    /// Whether the allocation below would change nothing of `Allocation::unsaturated`'s
    /// result, so that its thrusts are bit for bit the full allocation's: the same operations
    /// on the same numbers. The margin (far above rounding, far below anything physical) keeps
    /// the yaw bounds, which are computed with rounding, from deciding a case that is this
    /// close.
    #[inline]
    fn is_unsaturated(&self, rp: &[f64; 4], base: f64, f: &[f64; 4]) -> bool {
        let (lo, hi) = min_max(rp);
        let margin = self.margin();
        hi - lo <= self.f_max - self.f_min
            && base >= self.f_min - lo
            && base <= self.f_max - hi
            && f.iter().all(|fi| *fi > self.f_min + margin && *fi < self.f_max - margin)
    }

    fn margin(&self) -> f64 {
        1e-9 * (self.f_max - self.f_min)
    }

    fn roll_pitch(&self, tau: &Vec3) -> [f64; 4] {
        self.gains.roll_pitch(&V3::of(tau))
    }

    fn yaw(&self, i: usize) -> f64 {
        self.gains.yaw(i)
    }

    /// `mix` in every case, limits included.
    fn mix_saturating(&self, thrust: f64, tau: &Vec3) -> [f64; 4] {
        // The allocation is orthogonal for this layout, so each input has its own column.
        let span = self.f_max - self.f_min;

        // 1. Roll and pitch: scale them down only if their spread alone exceeds the range.
        let mut rp = self.roll_pitch(tau);
        let (lo, hi) = min_max(&rp);
        if hi - lo > span {
            let k = span / (hi - lo);
            rp.iter_mut().for_each(|d| *d *= k);
        }
        let (lo, hi) = min_max(&rp);

        // 2. Collective: move it as little as needed for roll and pitch to fit.
        let base = (thrust / 4.0).clamp(self.f_min - lo, (self.f_max - hi).max(self.f_min - lo));

        // 3. Yaw: the largest torque of the requested sign that keeps every rotor in range.
        let mut tau_z_lo = f64::NEG_INFINITY;
        let mut tau_z_hi = f64::INFINITY;
        for (i, d) in rp.iter().enumerate() {
            let f = base + d;
            let k = self.yaw(i);
            let (a, b) = ((self.f_min - f) / k, (self.f_max - f) / k);
            tau_z_lo = tau_z_lo.max(a.min(b));
            tau_z_hi = tau_z_hi.min(a.max(b));
        }
        let tau_z = if tau_z_lo <= tau_z_hi { tau.z.clamp(tau_z_lo, tau_z_hi) } else { 0.0 };

        let mut f = [0.0; 4];
        for i in 0..4 {
            f[i] = (base + rp[i] + self.yaw(i) * tau_z).clamp(self.f_min, self.f_max);
        }
        f
    }
}

fn min_max(x: &[f64; 4]) -> (f64, f64) {
    x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)))
}

/// Two mixers in lanes: `Mixer::mix` of both at once, bit for bit.
#[derive(Debug, Clone)]
pub(crate) struct MixerPair {
    gains: Allocation<Pair>,
    f_min: Pair,
    f_max: Pair,
    span: Pair,
    /// `f_min + margin` and `f_max - margin` (`Mixer::is_unsaturated`).
    inner: (Pair, Pair),
}

impl MixerPair {
    /// Lane 0 `a`, lane 1 `b`.
    pub fn new(a: &Mixer, b: &Mixer) -> Self {
        let lanes = |f: fn(&Mixer) -> f64| Pair::new([f(a), f(b)]);
        Self {
            gains: Allocation {
                roll: lanes(|m| m.gains.roll),
                pitch: lanes(|m| m.gains.pitch),
                yaw: lanes(|m| m.gains.yaw),
            },
            f_min: lanes(|m| m.f_min),
            f_max: lanes(|m| m.f_max),
            span: lanes(|m| m.f_max - m.f_min),
            inner: (lanes(|m| m.f_min + m.margin()), lanes(|m| m.f_max - m.margin())),
        }
    }

    /// `a.mix` in lane 0 and `b.mix` in lane 1. The test of `Mixer::is_unsaturated` runs in
    /// lanes; a lane that fails it takes its own mixer's full allocation.
    #[inline]
    pub fn mix(&self, a: &Mixer, b: &Mixer, thrust: Pair, tau: &V3<Pair>) -> [Pair; 4] {
        let (rp, base, f) = self.gains.unsaturated(thrust, tau);
        // NaN aside, min and max of the same four numbers; a NaN makes a thrust NaN, which fails.
        let lo = rp[0].fast_min(rp[1]).fast_min(rp[2]).fast_min(rp[3]);
        let hi = rp[0].fast_max(rp[1]).fast_max(rp[2]).fast_max(rp[3]);
        let (inner_lo, inner_hi) = self.inner;
        let fits = f.iter().fold(
            (hi - lo).simd_le(self.span) & base.simd_ge(self.f_min - lo) & base.simd_le(self.f_max - hi),
            |ok, fi| ok & fi.simd_gt(inner_lo) & fi.simd_lt(inner_hi),
        );
        if fits.all() {
            return f;
        }
        let fits = fits.to_bitmask();
        let (fa, fb) = split4(&f);
        let ([ta, tb], (tau_a, tau_b)) = (thrust.to_array(), tau.split());
        let fa = if fits & 1 != 0 { fa } else { a.mix(ta, &tau_a.vec3()) };
        let fb = if fits & 2 != 0 { fb } else { b.mix(tb, &tau_b.vec3()) };
        pair4(&fa, &fb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn mixer() -> Mixer {
        Mixer::new(&VehicleParams::racer())
    }

    proptest! {
        // docs/checks.md, Mixer round trip and priorities: mixing then unmixing round-trips
        // inside the limits.
        #[test]
        fn mix_then_unmix_round_trips_when_feasible(
            t in 4.0f64..16.0, tx in -0.1f64..0.1, ty in -0.1f64..0.1, tz in -0.02f64..0.02,
        ) {
            let m = mixer();
            let tau = Vec3::new(tx, ty, tz);
            let f = m.mix(t, &tau);
            let (t2, tau2) = m.unmix(&f);
            prop_assert!((t - t2).abs() < 1e-9);
            prop_assert!((tau - tau2).norm() < 1e-9);
        }

        // Yaw last: whenever the roll and pitch spread fits the rotors' range, roll and pitch
        // come out exactly as asked, and the yaw torque keeps its sign and gives, never grows.
        #[test]
        fn under_saturation_roll_and_pitch_are_kept_and_only_yaw_gives(
            t in -2.0f64..30.0, tx in -0.5f64..0.5, ty in -0.5f64..0.5, tz in -0.3f64..0.3,
        ) {
            let m = mixer();
            let tau = Vec3::new(tx, ty, tz);
            let (lo, hi) = min_max(&m.roll_pitch(&tau));
            prop_assume!(hi - lo <= m.f_max - m.f_min);
            let (_, got) = m.unmix(&m.mix(t, &tau));
            prop_assert!((got.x - tx).abs() < 1e-9 && (got.y - ty).abs() < 1e-9, "roll/pitch {got:?} for {tau:?}");
            prop_assert!(got.z * tz >= -1e-12 && got.z.abs() <= tz.abs() + 1e-9, "yaw {} for {tz}", got.z);
        }

        // Airmode (the collective moved so that roll and pitch fit, PX4's roll/pitch airmode):
        // no rotor goes beyond its limits for it, and the collective moves only when the roll
        // and pitch shares on the asked collective would put a rotor past a limit, and then
        // exactly as far as puts that rotor at the limit, no further.
        #[test]
        fn airmode_moves_the_collective_only_as_far_as_roll_and_pitch_need(
            t in -2.0f64..30.0, tx in -0.5f64..0.5, ty in -0.5f64..0.5, tz in -0.3f64..0.3,
        ) {
            let m = mixer();
            let tau = Vec3::new(tx, ty, tz);
            let (rp_lo, rp_hi) = min_max(&m.roll_pitch(&tau));
            prop_assume!(rp_hi - rp_lo <= m.f_max - m.f_min);
            let f = m.mix(t, &tau);
            let (lo, hi) = min_max(&f);
            prop_assert!(hi <= m.f_max + 1e-12 && lo >= m.f_min - 1e-12, "{f:?}");
            let (got, _) = m.unmix(&f);
            let (floor, ceiling) = (4.0 * (m.f_min - rp_lo), 4.0 * (m.f_max - rp_hi));
            let want = t.clamp(floor, ceiling);
            prop_assert!((got - want).abs() < 1e-9, "collective {got} for {t}: want {want} (range {floor}..{ceiling})");
        }

        #[test]
        fn mixed_thrusts_stay_within_limits(
            t in -10.0f64..40.0, tx in -3.0f64..3.0, ty in -3.0f64..3.0, tz in -1.0f64..1.0,
        ) {
            let m = mixer();
            let f = m.mix(t, &Vec3::new(tx, ty, tz));
            for fi in f {
                prop_assert!(fi >= m.f_min - 1e-12 && fi <= m.f_max + 1e-12);
            }
        }
    }

    /// The shortcut of `mix` away from the limits gives the full allocation's thrusts bit for
    /// bit, with the largest or smallest rotor thrust anywhere from 1 mN inside its limit to
    /// 1 mN beyond it. Catches: a shortcut that computes the thrusts differently, or takes a
    /// case the limits must decide.
    #[test]
    fn the_unsaturated_shortcut_is_the_full_allocation_bit_for_bit() {
        let m = mixer();
        let span = m.f_max - m.f_min;
        let mut compared = 0;
        for k in 0..400 {
            let x = f64::from(k);
            let tau = Vec3::new(0.05 * (0.7 * x).sin(), 0.05 * (1.3 * x).cos(), 0.01 * (0.3 * x).sin());
            // Put the largest (or the smallest) rotor thrust `gap` inside its limit.
            let offsets: [f64; 4] = std::array::from_fn(|i| m.roll_pitch(&tau)[i] + m.yaw(i) * tau.z);
            let (lo, hi) = min_max(&offsets);
            for gap in [-1e-3, -1e-12, 0.0, 1e-15, 1e-12, 1e-10, 0.5e-9 * span, 2e-9 * span, 1e-6, 1e-3] {
                for thrust in [4.0 * (m.f_max - gap - hi), 4.0 * (m.f_min + gap - lo)] {
                    let (fast, full) = (m.mix(thrust, &tau), m.mix_saturating(thrust, &tau));
                    assert_eq!(fast.map(f64::to_bits), full.map(f64::to_bits), "tau {tau:?}, thrust {thrust}");
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 400 * 20);
    }

    #[test]
    fn under_saturation_roll_pitch_are_kept_and_yaw_gives() {
        let m = mixer();
        // Near full thrust with a large yaw demand: yaw cannot be met, roll/pitch must be.
        let tau = Vec3::new(0.05, -0.04, 0.5);
        let f = m.mix(4.0 * m.f_max * 0.9, &tau);
        let (_, got) = m.unmix(&f);
        assert!((got.x - tau.x).abs() < 1e-9, "roll kept: {got:?}");
        assert!((got.y - tau.y).abs() < 1e-9, "pitch kept: {got:?}");
        assert!(got.z < tau.z, "yaw gives: {got:?}");
    }

    /// A roll and pitch demand the rotors cannot give is scaled down as a whole: the torque
    /// keeps its direction (roll to pitch), rather than being clipped rotor by rotor.
    #[test]
    fn an_infeasible_roll_pitch_demand_is_scaled_keeping_its_direction() {
        let m = mixer();
        let tau = Vec3::new(3.0, 1.0, 0.0);
        let f = m.mix(2.0 * (m.f_min + m.f_max), &tau);
        let (_, got) = m.unmix(&f);
        assert!(got.x > 0.0 && got.x < tau.x, "roll scaled down: {got:?}");
        assert!((got.y / got.x - tau.y / tau.x).abs() < 1e-9, "direction kept: {got:?}");
    }

    #[test]
    fn collective_gives_before_roll_and_pitch() {
        let m = mixer();
        let tau = Vec3::new(0.2, 0.0, 0.0);
        let f = m.mix(4.0 * m.f_max, &tau);
        let (t, got) = m.unmix(&f);
        assert!((got.x - tau.x).abs() < 1e-9);
        assert!(t < 4.0 * m.f_max);
    }
}
