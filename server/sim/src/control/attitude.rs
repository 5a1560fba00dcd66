//! Attitude feedback on body rates (Faessler, Fontana, Forster, Scaramuzza, ICRA 2015;
//! docs/reference-choices.md, Attitude feedback).

use crate::control::Gains;
use crate::frames::{Quat, Vec3};

/// w_fb = 2 sign(q_e.w) (k_rp q_e.x, k_rp q_e.y, k_yaw q_e.z) with q_e = q_est^-1 q_des,
/// the P (37) feedback term, in the estimated body frame.
pub(crate) fn feedback_rates(gains: &Gains, q_est: &Quat, q_des: &Quat) -> Vec3 {
    let q_e = q_est.inverse() * q_des;
    let q = q_e.quaternion();
    let sign = if q.w >= 0.0 { 2.0 } else { -2.0 };
    Vec3::new(sign * gains.k_rp * q.i, sign * gains.k_rp * q.j, sign * gains.k_yaw * q.k)
}
