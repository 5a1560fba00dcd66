//! Attitude feedback on body rates (docs/reference-choices.md, Attitude feedback): the law of
//! Faessler, Fontana, Forster, Scaramuzza (ICRA 2015) as the reference implements it, handing
//! over to the tilt-prioritised law of Brescianini and D'Andrea (IEEE TCST 2020) when the yaw
//! error is large.

use crate::control::Gains;
use crate::frames::{Quat, Vec3};

/// Below this yaw error (rad, 30 deg) the feedback is the reference's law alone.
const YAW_BLEND_START: f64 = std::f64::consts::FRAC_PI_6;
/// Above this yaw error (rad, 60 deg) it is the tilt-prioritised law alone.
const YAW_BLEND_END: f64 = std::f64::consts::FRAC_PI_3;

/// w_fb, the P (37) feedback term, in the estimated body frame, from q_e = q_est^-1 q_des.
///
/// The reference's law, `2 sign(q_e.w) (k_rp q_e.x, k_rp q_e.y, k_yaw q_e.z)`, reads the tilt
/// error through the vector part of q_e, which turns with half the yaw error: a yaw error of
/// 90 deg points the tilt correction 45 deg off, one of 180 deg at right angles to the tilt
/// that is needed. Splitting `q_e = q_xy q_z` into a tilt `q_xy` (no z part) and a yaw `q_z`
/// about z_B corrects the tilt about the right axis whatever the yaw error. Yaw errors that
/// large come from headings the vehicle cannot follow: the heading band of the feed-forward
/// (docs/reference-choices.md, Heading singularity) or yaw torque the rotors cannot give.
pub(crate) fn feedback_rates(gains: &Gains, q_est: &Quat, q_des: &Quat) -> Vec3 {
    let q_e = q_est.inverse() * q_des;
    let q = q_e.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let sign = if w >= 0.0 { 1.0 } else { -1.0 };
    let reference = 2.0 * sign * Vec3::new(gains.k_rp * x, gains.k_rp * y, gains.k_yaw * z);

    // |q_z| before normalising, cos(tilt error / 2): zero only for a tilt error of 180 deg,
    // where no tilt axis is better than another and the reference's law is kept.
    let n = w.hypot(z);
    let blend = smoothstep(2.0 * z.abs().atan2(w.abs()), YAW_BLEND_START, YAW_BLEND_END);
    if blend == 0.0 || n < 1e-9 {
        return reference;
    }
    // q_xy = (n, (w x - y z) / n, (w y + x z) / n, 0), q_z = (w, 0, 0, z) / n.
    let prioritised =
        2.0 * Vec3::new(gains.k_rp * (w * x - y * z) / n, gains.k_rp * (w * y + x * z) / n, sign * gains.k_yaw * z / n);
    reference + blend * (prioritised - reference)
}

/// 0 below `lo`, 1 above `hi`, and the cubic `3 u^2 - 2 u^3` of `u = (x - lo) / (hi - lo)`
/// between, so that the feedback has no kink at either end.
fn smoothstep(x: f64, lo: f64, hi: f64) -> f64 {
    let u = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> Gains {
        Gains::default()
    }

    fn yaw(angle: f64) -> Quat {
        Quat::from_axis_angle(&Vec3::z_axis(), angle)
    }

    fn tilt(axis: Vec3, angle: f64) -> Quat {
        Quat::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
    }

    /// Tilts about axes in the body xy plane, followed by a yaw of 0.4 rad (23 deg).
    #[test]
    fn small_yaw_errors_get_the_reference_law_exactly() {
        let q_est = tilt(Vec3::new(0.3, -0.2, 0.1), 0.7);
        for (axis, angle) in [(Vec3::x(), 0.4), (Vec3::new(1.0, 1.0, 0.0), 1.2), (Vec3::new(0.2, -1.0, 0.0), 2.5)] {
            let q_des = q_est * tilt(axis, angle) * yaw(0.4);
            let q = (q_est.inverse() * q_des).into_inner();
            let s = if q.w >= 0.0 { 2.0 } else { -2.0 };
            let g = gains();
            let want = Vec3::new(s * g.k_rp * q.i, s * g.k_rp * q.j, s * g.k_yaw * q.k);
            assert_eq!(feedback_rates(&g, &q_est, &q_des), want);
        }
    }

    /// With the yaw 150 deg off, a pure tilt error about body x is corrected about body x
    /// (the reference's law would turn the correction about 75 deg away from it).
    #[test]
    fn a_large_yaw_error_does_not_turn_the_tilt_correction() {
        let q_est = Quat::identity();
        let q_des = tilt(Vec3::x(), 0.3) * yaw(150f64.to_radians());
        let w = feedback_rates(&gains(), &q_est, &q_des);
        let tilt_part = Vec3::new(w.x, w.y, 0.0);
        assert!(tilt_part.angle(&Vec3::x()) < 1e-9, "{w:?}");
        assert!((tilt_part.norm() - 2.0 * gains().k_rp * (0.15f64).sin()).abs() < 1e-12, "{w:?}");
        assert!(w.z > 0.0, "{w:?}");
    }

    /// The yaw error swept from 0 to 180 deg on top of a fixed tilt error, in steps of
    /// 0.45 deg: no step of the feedback larger than a smooth law makes (about 0.1 rad/s).
    #[test]
    fn the_feedback_is_continuous_across_the_blend() {
        let q_est = tilt(Vec3::new(0.0, 1.0, 0.2), 0.5);
        let mut prev: Option<Vec3> = None;
        for k in 0..=400 {
            let angle = std::f64::consts::PI * f64::from(k) / 400.0 * 0.999;
            let w = feedback_rates(&gains(), &q_est, &(q_est * tilt(Vec3::y(), 0.6) * yaw(angle)));
            if let Some(p) = prev {
                assert!((w - p).norm() < 0.2, "jump at {angle}: {p:?} -> {w:?}");
            }
            prev = Some(w);
        }
    }
}
