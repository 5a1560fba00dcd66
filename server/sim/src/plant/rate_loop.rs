//! The flight controller's body-rate loop, run at the physics rate
//! (docs/reference-choices.md, Rate loop).

use crate::control::RateCommand;
use crate::frames::Vec3;
use crate::plant::RateLoopParams;

/// Discrete PD body-rate controller with feed-forward of w'_des:
/// J is the diagonal of principal moments.
/// tau = J (K_p (w_des - w) + K_d (w'_des - w') + w'_des) + w x J w.
#[derive(Debug, Clone)]
pub(crate) struct RateLoop {
    kp: Vec3,
    kd: Vec3,
    /// The previous measured rate, for the finite-difference w'. `None` until the first tick.
    w_prev: Option<Vec3>,
}

impl RateLoop {
    pub fn new(params: &RateLoopParams) -> Self {
        Self { kp: Vec3::from(params.kp), kd: Vec3::from(params.kd), w_prev: None }
    }

    pub fn reset(&mut self) {
        self.w_prev = None;
    }

    /// The torque for one tick of length `dt` given the measured rates `w`.
    pub fn torque(&mut self, cmd: &RateCommand, w: &Vec3, inertia: &Vec3, dt: f64) -> Vec3 {
        let w_dot = self.w_prev.map_or(cmd.w_dot_des, |prev| (w - prev) / dt);
        self.w_prev = Some(*w);
        let acc =
            self.kp.component_mul(&(cmd.w_des - w)) + self.kd.component_mul(&(cmd.w_dot_des - w_dot)) + cmd.w_dot_des;
        inertia.component_mul(&acc) + w.cross(&inertia.component_mul(w))
    }
}

/// The ideal plant's loop: continuous, torque applied as commanded, no derivative term.
#[inline]
pub(crate) fn ideal_torque(cmd: &RateCommand, kp: &Vec3, w: &Vec3, inertia: &Vec3) -> Vec3 {
    inertia.component_mul(&(kp.component_mul(&(cmd.w_des - w)) + cmd.w_dot_des)) + w.cross(&inertia.component_mul(w))
}
