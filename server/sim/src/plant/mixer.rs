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
    pub fn mix(&self, thrust: f64, tau: &Vec3) -> [f64; 4] {
        // The allocation is orthogonal for this layout, so each input has its own column.
        let roll = |i: usize| SIGN_Y[i] / (4.0 * self.arm_y);
        let pitch = |i: usize| -SIGN_X[i] / (4.0 * self.arm_x);
        let yaw = |i: usize| SPIN[i] / (4.0 * self.kappa);
        let span = self.f_max - self.f_min;

        // 1. Roll and pitch: scale them down only if their spread alone exceeds the range.
        let mut rp = [0.0; 4];
        for (i, d) in rp.iter_mut().enumerate() {
            *d = roll(i) * tau.x + pitch(i) * tau.y;
        }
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
            let k = yaw(i);
            let (a, b) = ((self.f_min - f) / k, (self.f_max - f) / k);
            tau_z_lo = tau_z_lo.max(a.min(b));
            tau_z_hi = tau_z_hi.min(a.max(b));
        }
        let tau_z = if tau_z_lo <= tau_z_hi { tau.z.clamp(tau_z_lo, tau_z_hi) } else { 0.0 };

        let mut f = [0.0; 4];
        for i in 0..4 {
            f[i] = (base + rp[i] + yaw(i) * tau_z).clamp(self.f_min, self.f_max);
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
