//! Reference inputs from the flat outputs: the feed-forward of the controller, TR (34)–(108),
//! with the special cases of TR §4.
//!
//! Every quantity here is a *reference* value (P §II): a function of the trajectory alone.
//! The estimated attitude enters only to break ties in the singular cases (TR (109), (110)).

use crate::control::DragCoefficients;
use crate::frames::{GRAVITY, Mat3, Quat, Vec3, quat_from_axes, skew, try_normalize, z_world};
use crate::trajectory::FlatOutput;

/// Below this norm a vector counts as zero, and below this magnitude a denominator does
/// (the reference implementation's threshold; docs/reference-choices.md, Singular cases).
const EPS: f64 = 1e-3;

/// The heading band: `s_0 = sin 20 deg`. Where `||y_C x z_B||` (TR (76)) is smaller, z_B is
/// within 20 deg of +-y_C, TR (34) is nearly singular and the exact yaw rate of TR (68) grows
/// as 1 / ||y_C x z_B||; the coefficient C_3 is held at `s_0` there
/// (docs/reference-choices.md, Heading singularity).
pub const HEADING_BAND: f64 = 0.342_020_143_325_668_7;

/// Orientation, thrust, body rates and angular accelerations that make the model fly the
/// flat outputs exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceInputs {
    /// R_ref = [x_B y_B z_B], TR (37).
    pub world_from_body: Mat3,
    /// R_ref as a quaternion.
    pub q_world_from_body: Quat,
    /// Mass-normalised collective thrust c, TR (41), m/s^2.
    pub c: f64,
    /// Collective thrust command c_cmd = c - k_h v_h^2, TR (42), m/s^2.
    pub c_cmd: f64,
    /// dc/dt, TR (99), m/s^3.
    pub c_dot: f64,
    /// Body rates w_ref in the reference body frame, TR (66)–(68), rad/s.
    pub w_body: Vec3,
    /// Angular accelerations dw_ref/dt in the reference body frame, TR (103)–(105), rad/s^2.
    pub w_dot_body: Vec3,
}

/// Computes the reference inputs for `flat` under the drag model `drag`.
///
/// `x_b_est` and `z_b_est` are the estimated body axes; they are used only when the
/// reference attitude is not defined by the trajectory (TR §4).
pub fn reference_inputs(flat: &FlatOutput, drag: &DragCoefficients, x_b_est: &Vec3, z_b_est: &Vec3) -> ReferenceInputs {
    let (dx, dy, dz) = (drag.dx, drag.dy, drag.dz);
    let (v, a, j, s) = (flat.v, flat.a, flat.j, flat.s);
    let (sin_psi, cos_psi) = flat.psi.sin_cos();
    let x_c = Vec3::new(cos_psi, sin_psi, 0.0); // P (9)
    let y_c = Vec3::new(-sin_psi, cos_psi, 0.0); // P (10)

    let thrust_dir = a + GRAVITY * z_world();
    let alpha = thrust_dir + dx * v; // TR (38)
    let beta = thrust_dir + dy * v; // TR (39)

    // TR (34), or TR (109) when y_C x alpha vanishes. With z_W . alpha < 0 (inverted flight)
    // this keeps the continuous solution whose heading is 180 deg off the reference (TR §4).
    let x_b = try_normalize(&y_c.cross(&alpha), EPS)
        .or_else(|| try_normalize(&(x_b_est - x_b_est.dot(&y_c) * y_c), EPS))
        .unwrap_or(x_c);
    // TR (35), or TR (110) when beta x x_B vanishes.
    let y_b = try_normalize(&beta.cross(&x_b), EPS).or_else(|| try_normalize(&z_b_est.cross(&x_b), EPS)).unwrap_or(y_c);
    let z_b = x_b.cross(&y_b); // TR (36)
    // TR (34)-(36) fix the axes only up to sign: when alpha and beta point opposite ways (a
    // level descent faster than g/d_x) they can yield a body turned by 180 deg or thrusting
    // downwards. Pick the variant with c >= 0 and y_C . y_B >= 0, the one P (34) and TR (48)
    // assume; truly inverted flight already satisfies both and is left as TR §4 describes.
    let (mut x_b, mut y_b, mut z_b) = (x_b, y_b, z_b);
    if z_b.dot(&(thrust_dir + dz * v)) < 0.0 {
        x_b = -x_b;
        z_b = -z_b;
    }
    if y_c.dot(&y_b) < 0.0 {
        x_b = -x_b;
        y_b = -y_b;
    }

    let c = z_b.dot(&(thrust_dir + dz * v)); // TR (41)
    let v_h = v.dot(&(x_b + y_b));
    let c_cmd = c - drag.kh * v_h * v_h; // TR (42)

    // TR (69)–(77).
    let (xv, yv, zv) = (x_b.dot(&v), y_b.dot(&v), z_b.dot(&v));
    let b1 = c - (dz - dx) * zv;
    let c1 = -(dx - dy) * yv;
    let d1 = x_b.dot(&j) + dx * x_b.dot(&a);
    let a2 = c + (dy - dz) * zv;
    let c2 = (dx - dy) * xv;
    let d2 = -y_b.dot(&j) - dy * y_b.dot(&a);
    let b3 = -y_c.dot(&z_b);
    // ||y_C x z_B|| in TR (76) equals |y_C . y_B| because y_C is perpendicular to x_B; the
    // signed y_C . y_B is the exact coefficient (docs/reference-choices.md, Coefficient C_3).
    // Inside the heading band it is held at s_0: the rates of TR (66)-(68) and (103)-(105)
    // then stay bounded while R_ref turns about z_B as fast as TR (34) says, and the attitude
    // feedback makes up the difference (docs/reference-choices.md, Heading singularity).
    let c3 = y_c.dot(&y_b).max(HEADING_BAND);
    let d3 = flat.psi_dot * x_c.dot(&x_b);

    let world_from_body = Mat3::from_columns(&[x_b, y_b, z_b]);
    let q_world_from_body = quat_from_axes(&x_b, &y_b, &z_b);
    let den = b1 * c3 - b3 * c1;
    if a2.abs() < EPS || den.abs() < EPS {
        // Ballistic flight: rates undefined, set to zero (TR §4). With C_3 >= s_0 the
        // denominators vanish only where the thrust terms B_1, A_2 do, or (d_x != d_y) where
        // B_1 C_3 is as small as the drag coupling B_3 C_1.
        return ReferenceInputs {
            world_from_body,
            q_world_from_body,
            c,
            c_cmd,
            c_dot: z_b.dot(&j) + dz * z_b.dot(&a),
            w_body: Vec3::zeros(),
            w_dot_body: Vec3::zeros(),
        };
    }

    // TR (66)–(68).
    let wx = (-b1 * c2 * d3 + b1 * c3 * d2 - b3 * c1 * d2 + b3 * c2 * d1) / (a2 * den);
    let wy = (-c1 * d3 + c3 * d1) / den;
    let wz = (b1 * d3 - b3 * d1) / den;
    let w = Vec3::new(wx, wy, wz);

    // TR (99).
    let c_dot = z_b.dot(&j) + wx * (dy - dz) * yv + wy * (dz - dx) * xv + dz * z_b.dot(&a);

    // TR (79): xi = R (W^2 D + D W^2 + 2 W D W^T) R^T v + 2 R (W D + D W^T) R^T a + R D R^T j.
    let w_hat = skew(&w);
    let d = drag.matrix();
    let r = &world_from_body;
    let v_body = r.transpose() * v;
    let a_body = r.transpose() * a;
    let j_body = r.transpose() * j;
    let w_hat2 = w_hat * w_hat;
    let xi = r
        * ((w_hat2 * d + d * w_hat2 + 2.0 * w_hat * d * w_hat.transpose()) * v_body
            + 2.0 * (w_hat * d + d * w_hat.transpose()) * a_body
            + d * j_body);

    // TR (106)–(108).
    let e1 = x_b.dot(&s) - 2.0 * c_dot * wy - c * wx * wz + x_b.dot(&xi);
    let e2 = -y_b.dot(&s) - 2.0 * c_dot * wx + c * wy * wz - y_b.dot(&xi);
    let e3 = flat.psi_ddot * x_c.dot(&x_b) + 2.0 * flat.psi_dot * wz * x_c.dot(&y_b)
        - 2.0 * flat.psi_dot * wy * x_c.dot(&z_b)
        - wx * wy * y_c.dot(&y_b)
        - wx * wz * y_c.dot(&z_b);

    // TR (103)–(105).
    let w_dot = Vec3::new(
        (-b1 * c2 * e3 + b1 * c3 * e2 - b3 * c1 * e2 + b3 * c2 * e1) / (a2 * den),
        (-c1 * e3 + c3 * e1) / den,
        (b1 * e3 - b3 * e1) / den,
    );

    ReferenceInputs { world_from_body, q_world_from_body, c, c_cmd, c_dot, w_body: w, w_dot_body: w_dot }
}
