//! The angular-acceleration feed-forward against finite differences of the body rates, inside
//! and outside the heading band (docs/reference-choices.md#heading-singularity, "The
//! feed-forward inside the band").
//!
//! Outside the band w'_ref of TR (103)–(105) is the time derivative of w_ref. Inside it C_3 is
//! held at s_0, and w'_ref is the derivative the held rates would have if R_ref turned with
//! them; R_ref itself (TR (34)) swings about z_B at the exact, unbounded yaw rate, and the true
//! derivative of the held rates carries that swing. The feed-forward is kept bounded instead;
//! these tests pin both halves.

use quadzen_sim::control::{DragCoefficients, HEADING_BAND, reference_inputs};
use quadzen_sim::frames::Vec3;
use quadzen_sim::scenario::Scenario;
use quadzen_sim::trajectory::Reference;

/// A vertical loop of radius 2 m at 5 m/s in `plane` with the heading turning at `rate`.
fn reference(plane: &str, rate: f64) -> Reference {
    let text = format!(
        "name = \"loop\"\n[episode]\nloops = 1\n[trajectory]\nkind = \"circle\"\ncenter = [0.0, 0.0, 4.0]\n\
         radius = 2.0\nspeed = 5.0\nplane = \"{plane}\"\n[heading]\nkind = \"rate\"\nrate = {rate:?}\n"
    );
    Scenario::from_toml(&text, "loop").unwrap_or_else(|e| panic!("{e}")).reference().clone()
}

/// What the loops showed: the worst relative |FD - w'_ref| outside the band, and inside it the
/// number of samples, the worst |FD - w'_ref| and the largest |w'_ref| and |FD|, rad/s^2.
#[derive(Debug, Default)]
struct Pass {
    worst_outside: f64,
    inside: usize,
    worst_inside: f64,
    w_dot_inside: f64,
    fd_inside: f64,
}

fn pass(r: &Reference, drag: &DragCoefficients) -> Pass {
    let h = 1e-5;
    let inputs = |t: f64| reference_inputs(&r.sample(t), drag, &Vec3::x(), &Vec3::z());
    // y_C . y_B, the exact C_3, at t.
    let c3 = |t: f64| {
        let psi = r.sample(t).psi;
        Vec3::new(-psi.sin(), psi.cos(), 0.0).dot(&inputs(t).world_from_body.column(1).into_owned())
    };
    let mut out = Pass::default();
    for k in 0..9000 {
        let t = 0.0011 * k as f64;
        let (before, now, after) = (inputs(t - h), inputs(t), inputs(t + h));
        let fd = (after.w_body - before.w_body) / (2.0 * h);
        let err = (fd - now.w_dot_body).norm();
        let (c_before, c_now, c_after) = (c3(t - h), c3(t), c3(t + h));
        assert!(now.w_dot_body.iter().all(|x| x.is_finite()), "t {t}: {:?}", now.w_dot_body);
        if c_before.max(c_now).max(c_after) < HEADING_BAND {
            out.inside += 1;
            out.worst_inside = out.worst_inside.max(err);
            out.w_dot_inside = out.w_dot_inside.max(now.w_dot_body.norm());
            out.fd_inside = out.fd_inside.max(fd.norm());
        } else if c_now > HEADING_BAND + 0.01 {
            out.worst_outside = out.worst_outside.max(err / (1.0 + fd.norm()));
        }
    }
    out
}

/// On loops through the band (x–z and y–z, heading rates 0.5 and -1 rad/s, with and without
/// drag): outside it w'_ref is the derivative of w_ref to 1e-6 (measured 2e-8, the difference
/// quotient's own error); inside it, it is not (measured |FD - w'_ref| up to 165 rad/s^2 where
/// the finite difference reaches 209), and it stays finite.
///
/// Catches: a TR (103)–(105) that is not the derivative of TR (66)–(68) outside the band, or
/// a band that stops passing through these loops.
#[test]
fn angular_acceleration_is_the_rates_derivative_outside_the_band_only() {
    for (plane, rate) in [("vertical_xz", 0.5), ("vertical_xz", -1.0), ("vertical_yz", 0.5)] {
        let r = reference(plane, rate);
        for drag in [DragCoefficients::NONE, DragCoefficients::CIRCLE_ID] {
            let p = pass(&r, &drag);
            eprintln!("{plane}, heading {rate} rad/s, d_x {}: {p:?}", drag.dx);
            assert!(p.worst_outside < 1e-6, "{plane} {rate} {drag:?}: outside the band {p:?}");
            assert!(p.inside > 100, "{plane} {rate}: the loop should pass through the band: {p:?}");
            assert!(p.worst_inside > 1.0, "{plane} {rate}: inside the band w'_ref is not the derivative: {p:?}");
        }
    }
}
