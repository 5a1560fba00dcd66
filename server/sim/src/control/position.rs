//! Position control: desired acceleration, thrust command and desired attitude, P (31)–(36).

use crate::control::Gains;
use crate::frames::{GRAVITY, Mat3, Quat, Vec3, quat_from_axes, try_normalize, z_world};

/// Per-axis PD feedback with clamped errors, P (32). Errors are reference minus estimate.
pub(crate) fn feedback_acceleration(gains: &Gains, pos_err: &Vec3, vel_err: &Vec3) -> Vec3 {
    let clamp = |x: f64, m: f64| x.clamp(-m, m);
    Vec3::new(
        gains.kp_xy * clamp(pos_err.x, gains.max_pos_err_xy) + gains.kd_xy * clamp(vel_err.x, gains.max_vel_err_xy),
        gains.kp_xy * clamp(pos_err.y, gains.max_pos_err_xy) + gains.kd_xy * clamp(vel_err.y, gains.max_vel_err_xy),
        gains.kp_z * clamp(pos_err.z, gains.max_pos_err_z) + gains.kd_z * clamp(vel_err.z, gains.max_vel_err_z),
    )
}

/// a_des = a_fb + a_ref - a_rd + g z_W, with a_rd = -R_ref D R_ref^T v_ref, P (31).
pub(crate) fn desired_acceleration(a_fb: &Vec3, a_ref: &Vec3, r_ref: &Mat3, d: &Mat3, v_ref: &Vec3) -> Vec3 {
    let a_rd = -(r_ref * (d * (r_ref.transpose() * v_ref)));
    a_fb + a_ref - a_rd + GRAVITY * z_world()
}

/// The attitude that points the thrust along `a_des` and respects the heading psi, P (33)–(35).
/// Falls back to the estimated z_B when |a_des| vanishes and to TR (109) for x_B
/// (docs/reference-choices.md, Desired attitude).
pub(crate) fn desired_attitude(a_des: &Vec3, psi: f64, x_b_est: &Vec3, z_b_est: &Vec3) -> Quat {
    let (sin_psi, cos_psi) = psi.sin_cos();
    let x_c = Vec3::new(cos_psi, sin_psi, 0.0);
    let y_c = Vec3::new(-sin_psi, cos_psi, 0.0);
    let z_b = try_normalize(a_des, 1e-3).unwrap_or(*z_b_est); // P (33)
    let x_b = try_normalize(&y_c.cross(&z_b), 1e-3) // P (34)
        .or_else(|| try_normalize(&(x_b_est - x_b_est.dot(&y_c) * y_c), 1e-3))
        .unwrap_or(x_c);
    let y_b = z_b.cross(&x_b); // P (35)
    quat_from_axes(&x_b, &y_b, &z_b)
}

/// c_cmd = max(a_des . z_B, c_min) - k_h (v^T (x_B + y_B))^2 on the *estimated* axes, P (36).
pub(crate) fn collective_command(a_des: &Vec3, r_est: &Mat3, v_est: &Vec3, kh: f64, c_min: f64) -> f64 {
    let x_b = r_est.column(0);
    let y_b = r_est.column(1);
    let z_b = r_est.column(2);
    let v_h = v_est.dot(&(x_b + y_b));
    a_des.dot(&z_b).max(c_min) - kh * v_h * v_h
}
