//! Effect (l): drag that grows faster than the airspeed. P (2) makes the drag linear in the
//! body-frame airspeed, with constant coefficients; the paper's own identifications say its
//! vehicle's were not: on the same circle they gave (d_x, d_y) = (0.425, 0.256) 1/s at
//! 2.8 m/s and (0.544, 0.386) at 4 m/s (P §VII-C), 28 % and 51 % more at 43 % more speed,
//! while the thrust, and with it the rotor-speed scaling of effect (a), rises by only 5 %
//! between the two. The plant adds the textbook form of such a term, a drag quadratic in the
//! airspeed (the parasitic drag of the airframe, 1/2 rho C_d A |v| v, per body axis):
//! a = -R K |v_air| R^T v_air, K = diag(k_x, k_y, k_z) mass-normalised, 1/m.
//!
//! On a trajectory flown at one constant speed (the circle) it is indistinguishable from a
//! larger linear D, so a controller with constant D identified there cancels it; where the
//! speed varies along the path (the lemniscate, the ramps) it does not.

use crate::plant::lane::{Lane, V3};

/// The body-frame drag acceleration's magnitude per axis, `K |v_air| v_air_body`, to add to
/// the rotor drag's `D v_air_body` (both subtracted along the body axes, P (2)).
#[inline(always)]
pub(crate) fn quadratic<T: Lane>(k: V3<T>, v_air_body: V3<T>) -> V3<T> {
    let speed = v_air_body.dot(v_air_body).sqrt();
    k.component_mul(v_air_body).scale(speed)
}
