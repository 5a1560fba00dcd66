//! Integral action on the position error: the "I" of a PID position loop, off by default.
//!
//! The paper's position loop is PD, P (32), so a constant force it does not model (a steady
//! wind, a mass error) leaves a steady-state position error of a_dist / k_p. The integral
//! term accumulates the position error into an acceleration that cancels it, as the PID
//! position loop of Mellinger and Kumar's controller in its Crazyflie implementation does
//! (`docs/tuning.md`, The integral term):
//!
//! a_i(k) = sat_A( a_i(k-1) + K_i sat_E(e_p(k)) Δt ),   a_fb = K_p sat_E(e_p) + K_d sat_V(e_v) + a_i.
//!
//! Anti-windup is twofold, per axis: the error integrated is the clamped one, sat_E, that the
//! P term uses (a large transient, e.g. a start away from the reference, integrates no faster
//! than an error at the clamp), and the state itself is clamped to ±A m/s^2 (a bounded
//! disturbance needs a bounded correction; the clamp bounds the overshoot after a gust
//! reverses). The state is held in acceleration units, so the limit does not move when K_i
//! is retuned.

use crate::control::Gains;
use crate::frames::Vec3;

/// The integrator's state: the accumulated feedback acceleration a_i, world, m/s^2.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct PositionIntegral {
    a_i: Vec3,
}

impl PositionIntegral {
    /// Adds one control period `dt` of the position error `pos_err` (reference minus
    /// estimate).
    pub(crate) fn advance(&mut self, gains: &Gains, pos_err: &Vec3, dt: f64) {
        let clamp = |x: f64, m: f64| x.clamp(-m, m);
        let step = |a: f64, e: f64, ki: f64, e_max: f64, a_max: f64| clamp(a + ki * clamp(e, e_max) * dt, a_max);
        let (xy, z) = (gains.max_pos_err_xy, gains.max_pos_err_z);
        self.a_i = Vec3::new(
            step(self.a_i.x, pos_err.x, gains.ki_xy, xy, gains.integral_limit_xy),
            step(self.a_i.y, pos_err.y, gains.ki_xy, xy, gains.integral_limit_xy),
            step(self.a_i.z, pos_err.z, gains.ki_z, z, gains.integral_limit_z),
        );
    }

    /// The integral's acceleration a_i, m/s^2.
    pub(crate) fn acceleration(&self) -> Vec3 {
        self.a_i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> Gains {
        Gains { ki_xy: 2.0, ki_z: 3.0, integral_limit_xy: 1.0, integral_limit_z: 0.5, ..Gains::default() }
    }

    #[test]
    fn integrates_the_clamped_error_and_clamps_the_state() {
        let g = gains();
        let mut i = PositionIntegral::default();
        i.advance(&g, &Vec3::new(0.1, -0.1, 0.1), 0.5);
        assert!((i.acceleration() - Vec3::new(0.1, -0.1, 0.15)).norm() < 1e-12);
        // An error beyond the P clamp (0.6 m in xy) integrates as the clamp.
        let mut j = PositionIntegral::default();
        j.advance(&g, &Vec3::new(5.0, 0.0, 0.0), 0.1);
        assert!((j.acceleration().x - 2.0 * 0.6 * 0.1).abs() < 1e-12);
        for _ in 0..1000 {
            i.advance(&g, &Vec3::new(0.5, -0.5, 0.3), 0.1);
        }
        assert_eq!(i.acceleration(), Vec3::new(1.0, -1.0, 0.5));
    }
}
