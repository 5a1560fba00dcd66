//! Thrust mixing with saturation, after Faessler, Falanga and Scaramuzza (RA-L 2017;
//! docs/reference-choices.md, Mixer):
//! roll and pitch torques are kept first, then the collective thrust, then the yaw torque.
//!
//! Rotor order and positions in the body frame (x forward, y left):
//! 0 front-left (+l_x, +l_y), 1 rear-left (-l_x, +l_y), 2 rear-right (-l_x, -l_y),
//! 3 front-right (+l_x, -l_y). Rotor i adds the yaw torque `SPIN[i] * kappa * f_i`.

use crate::frames::Vec3;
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
    /// The allocation's column magnitudes 1 / (4 l_y), 1 / (4 l_x), 1 / (4 kappa): each rotor's
    /// entry is one of them times its sign, which is the same number as dividing the sign.
    roll_gain: f64,
    pitch_gain: f64,
    yaw_gain: f64,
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
            roll_gain: 1.0 / (4.0 * vehicle.arm_y),
            pitch_gain: 1.0 / (4.0 * vehicle.arm_x),
            yaw_gain: 1.0 / (4.0 * vehicle.yaw_moment_ratio),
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
        // Away from the limits no step of the allocation below changes anything, and the
        // rotor thrusts are its last line evaluated directly: the same operations on the same
        // numbers, so bit for bit the same result. The margin (far above rounding, far below
        // anything physical) keeps the yaw bounds, which are computed with rounding, from
        // deciding a case that is this close.
        let rp = self.roll_pitch(tau);
        let (lo, hi) = min_max(&rp);
        let base = thrust / 4.0;
        let margin = 1e-9 * (self.f_max - self.f_min);
        if hi - lo <= self.f_max - self.f_min && base >= self.f_min - lo && base <= self.f_max - hi {
            let f: [f64; 4] = std::array::from_fn(|i| base + rp[i] + self.yaw(i) * tau.z);
            if f.iter().all(|fi| *fi > self.f_min + margin && *fi < self.f_max - margin) {
                return f;
            }
        }
        self.mix_saturating(thrust, tau)
    }

    /// Each rotor's share of the roll and pitch torques.
    #[inline]
    fn roll_pitch(&self, tau: &Vec3) -> [f64; 4] {
        std::array::from_fn(|i| SIGN_Y[i] * self.roll_gain * tau.x + -SIGN_X[i] * self.pitch_gain * tau.y)
    }

    /// The allocation's yaw entry of rotor `i`.
    #[inline]
    fn yaw(&self, i: usize) -> f64 {
        SPIN[i] * self.yaw_gain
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
