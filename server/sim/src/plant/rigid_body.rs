//! The rigid-body dynamics with rotor drag, P (1)–(5), one RK4 step at a time, written in lanes
//! (`lane`): the same kernel steps one plant or two in lockstep.

use crate::frames::{GRAVITY, Quat, Vec3};
use crate::plant::State;
use crate::plant::airframe_drag;
use crate::plant::lane::{Lane, Pair, V3};

/// What drives the body during one physics step besides its state and the actuation.
#[derive(Clone, Copy)]
pub(crate) struct Inputs<T> {
    /// Principal moments of inertia (J is diagonal in the body frame).
    pub inertia: V3<T>,
    pub kh: T,
    /// The A and B torque terms of P (4), `None` when both are zero (every shipped plant).
    pub torque_ab: Option<(V3<T>, V3<T>)>,
    pub wind: V3<T>,
    /// Effect (l)'s K, `None` when zero (every preset but `paper`).
    pub drag_quadratic: Option<V3<T>>,
}

/// The actuation at one RK4 stage: what the rotors exert (`motors`), or the ideal plant's
/// commanded thrust and torque.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stage<T> {
    /// Collective thrust over mass, before the k_h term of P (5), m/s^2.
    pub c: T,
    /// Body torque, N m.
    pub tau: V3<T>,
    /// The drag coefficients D at this stage (effect (a)), 1/s.
    pub drag: V3<T>,
    /// The rotors' angular momentum along z_B, N m s: tau_g = w x (0, 0, h_z), P (4). Zero
    /// without the gyroscopic torque.
    pub h_z: T,
}

/// The part of the state RK4 carries between stages: the quaternion as raw coordinates
/// (x, y, z, w), not renormalised mid-step. The position enters no derivative, and the rotor
/// thrusts are known in closed form (`motors`), so neither is a stage variable. Also the
/// derivative of itself.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Body<T> {
    pub v: V3<T>,
    pub q: [T; 4],
    pub w: V3<T>,
}

impl<T: Lane> Body<T> {
    /// `self + h * d`.
    #[inline(always)]
    fn add_scaled(&self, d: &Self, h: T) -> Self {
        let q = std::array::from_fn(|i| self.q[i] + h * d.q[i]);
        Self { v: self.v.add(d.v.scale(h)), q, w: self.w.add(d.w.scale(h)) }
    }

    #[inline(always)]
    fn add(&self, d: &Self) -> Self {
        let q = std::array::from_fn(|i| self.q[i] + d.q[i]);
        Self { v: self.v.add(d.v), q, w: self.w.add(d.w) }
    }

    /// R from the raw quaternion, rows first, scaled by 2 / |q|^2 so that it is a rotation
    /// although q drifts off unit length between stages.
    #[inline(always)]
    fn rotation(&self) -> [[T; 3]; 3] {
        let [x, y, z, w] = self.q;
        let s = T::splat(2.0) / (x * x + y * y + z * z + w * w);
        let (xs, ys, zs) = (x * s, y * s, z * s);
        let (wx, wy, wz) = (w * xs, w * ys, w * zs);
        let (xx, xy, xz) = (x * xs, x * ys, x * zs);
        let (yy, yz, zz) = (y * ys, y * zs, z * zs);
        let one = T::splat(1.0);
        [[one - (yy + zz), xy - wz, xz + wy], [xy + wz, one - (xx + zz), yz - wx], [xz - wy, yz + wx, one - (xx + yy)]]
    }

    /// The quaternion at unit length, as nalgebra's `new_normalize` makes it.
    #[inline(always)]
    fn normalized(mut self) -> Self {
        let [x, y, z, w] = self.q;
        let n = ((x * x + z * z) + (y * y + w * w)).sqrt();
        self.q = self.q.map(|c| c / n);
        self
    }
}

/// `r * v`, summed as nalgebra's matrix-vector product.
#[inline(always)]
fn mul<T: Lane>(r: &[[T; 3]; 3], v: V3<T>) -> V3<T> {
    let row = |i: usize| r[i][0] * v.x + r[i][1] * v.y + r[i][2] * v.z;
    V3::new(row(0), row(1), row(2))
}

/// `r^T * v`.
#[inline(always)]
fn tr_mul<T: Lane>(r: &[[T; 3]; 3], v: V3<T>) -> V3<T> {
    let col = |j: usize| r[0][j] * v.x + r[1][j] * v.y + r[2][j] * v.z;
    V3::new(col(0), col(1), col(2))
}

impl Inputs<Pair> {
    /// Lane 0 from `a`, lane 1 from `b`; the A and B terms only if both have them.
    pub fn pair(a: &Inputs<f64>, b: &Inputs<f64>) -> Self {
        let torque_ab = match (a.torque_ab, b.torque_ab) {
            (Some((aa, ab)), Some((ba, bb))) => Some((V3::pair(aa, ba), V3::pair(ab, bb))),
            _ => None,
        };
        let drag_quadratic = match (a.drag_quadratic, b.drag_quadratic) {
            (Some(ka), Some(kb)) => Some(V3::pair(ka, kb)),
            _ => None,
        };
        Self {
            inertia: V3::pair(a.inertia, b.inertia),
            kh: Pair::new([a.kh, b.kh]),
            torque_ab,
            wind: V3::pair(a.wind, b.wind),
            drag_quadratic,
        }
    }
}

impl Stage<Pair> {
    /// Lane 0 from `a`, lane 1 from `b`.
    pub fn pair(a: &Stage<f64>, b: &Stage<f64>) -> Self {
        Self {
            c: Pair::new([a.c, b.c]),
            tau: V3::pair(a.tau, b.tau),
            drag: V3::pair(a.drag, b.drag),
            h_z: Pair::new([a.h_z, b.h_z]),
        }
    }

    /// Lane 0 and lane 1.
    pub fn split(&self) -> (Stage<f64>, Stage<f64>) {
        let ([ca, cb], [ha, hb]) = (self.c.to_array(), self.h_z.to_array());
        let ((ta, tb), (da, db)) = (self.tau.split(), self.drag.split());
        (Stage { c: ca, tau: ta, drag: da, h_z: ha }, Stage { c: cb, tau: tb, drag: db, h_z: hb })
    }
}

impl Body<f64> {
    pub fn of(s: &State) -> Self {
        let q = s.q.quaternion().coords;
        Self { v: V3::of(&s.v), q: [q.x, q.y, q.z, q.w], w: V3::of(&s.w) }
    }

    /// Writes this (normalised) body and the position `p` into `s`.
    pub fn store(&self, p: V3<f64>, s: &mut State) {
        let [x, y, z, w] = self.q;
        s.p = p.vec3();
        s.v = self.v.vec3();
        s.q = Quat::new_unchecked(nalgebra::Quaternion::new(w, x, y, z));
        s.w = self.w.vec3();
    }
}

impl Body<Pair> {
    /// Lane 0 from `a`, lane 1 from `b`.
    pub fn pair(a: &Body<f64>, b: &Body<f64>) -> Self {
        Self { v: V3::pair(a.v, b.v), q: std::array::from_fn(|i| Pair::new([a.q[i], b.q[i]])), w: V3::pair(a.w, b.w) }
    }

    pub fn split(&self) -> (Body<f64>, Body<f64>) {
        let (va, vb) = self.v.split();
        let (wa, wb) = self.w.split();
        let q = self.q.map(Pair::to_array);
        let (qa, qb) = (q.map(|c| c[0]), q.map(|c| c[1]));
        (Body { v: va, q: qa, w: wa }, Body { v: vb, q: qb, w: wb })
    }
}

/// One RK4 step of `dt` from `x0` at position `p` (advanced in place): the new body, its
/// quaternion renormalised. `drive(k, w)` is the actuation at the step's start (k = 0), middle
/// (1) and end (2), for body rates `w` at that stage. The rotor thrusts are the caller's
/// (`motors`).
#[inline(always)]
pub(crate) fn step<T: Lane>(
    p: &mut V3<T>,
    x0: &Body<T>,
    dt: T,
    u: &Inputs<T>,
    drive: impl Fn(usize, &V3<T>) -> Stage<T>,
) -> Body<T> {
    let half = T::splat(0.5) * dt;
    let k1 = derivative(x0, u, &drive(0, &x0.w));
    let x2 = x0.add_scaled(&k1, half);
    let k2 = derivative(&x2, u, &drive(1, &x2.w));
    let x3 = x0.add_scaled(&k2, half);
    let k3 = derivative(&x3, u, &drive(1, &x3.w));
    let x4 = x0.add_scaled(&k3, dt);
    let k4 = derivative(&x4, u, &drive(2, &x4.w));
    // x1 = x0 + dt/6 (k1 + 2 k2 + 2 k3 + k4); P (1), p' = v, with the stages' velocities.
    let sixth = dt / T::splat(6.0);
    let x1 = x0.add_scaled(&k1.add(&k4).add_scaled(&k2.add(&k3), T::splat(2.0)), sixth);
    *p = p.add(x0.v.add(x4.v).add(x2.v.add(x3.v).scale(T::splat(2.0))).scale(sixth));
    x1.normalized()
}

/// The factor on D of `DragModel::RotorSpeed`: the mean of Omega_i / Omega_hover over the
/// rotors, from the sum of sqrt(f_i) (rotor speed is proportional to sqrt(thrust)).
#[inline(always)]
pub(crate) fn rotor_speed_drag_scale<T: Lane>(sqrt_thrust_sum: T, sqrt_f_hover: T) -> T {
    sqrt_thrust_sum / (T::splat(4.0) * sqrt_f_hover)
}

/// The rotor-drag acceleration -R D R^T v_air of P (2), with D scaled by `scale`.
#[inline]
pub(crate) fn drag_acceleration(r: &crate::frames::Mat3, v_air_body: &Vec3, drag: &Vec3, scale: f64) -> Vec3 {
    -(r * (scale * drag.component_mul(v_air_body)))
}

/// d/dt of (v, q, w), P (2)–(4) with the thrust model (5); p' = v (P (1)) is the
/// integrator's.
#[inline(always)]
fn derivative<T: Lane>(x: &Body<T>, u: &Inputs<T>, f: &Stage<T>) -> Body<T> {
    let r = x.rotation();
    let v_air = x.v.sub(u.wind);
    let v_air_body = tr_mul(&r, v_air);
    // v_h = v_air . (x_B + y_B), P (5), read in body coordinates.
    let v_h = v_air_body.x + v_air_body.y;
    let c = f.c + u.kh * v_h * v_h; // P (5)

    // P (2): v' = c z_B - R D R^T v_air - g z_W, as R (c e_z - D R^T v_air) - g z_W.
    let drag_body = f.drag.component_mul(v_air_body);
    let drag_body = match u.drag_quadratic {
        Some(k) => drag_body.add(airframe_drag::quadratic(k, v_air_body)), // (l)
        None => drag_body,
    };
    let mut v_dot = mul(&r, V3::new(-drag_body.x, -drag_body.y, c - drag_body.z));
    v_dot.z = v_dot.z - T::splat(GRAVITY);
    // P (3) as q' = q (0, w / 2), with the quaternion's coordinates (x, y, z, w).
    let half_w = x.w.scale(T::splat(0.5));
    let [qx, qy, qz, qw] = x.q;
    let q_v = V3::new(qx, qy, qz);
    let q_v_dot = half_w.scale(qw).add(q_v.cross(half_w));
    let q_dot = [q_v_dot.x, q_v_dot.y, q_v_dot.z, -q_v.dot(half_w)];
    // P (4): J w' = tau - w x J w - tau_g - A R^T v_air - B w, with tau_g = w x (0, 0, h_z)
    // folded into the first cross product.
    let mut angular_momentum = u.inertia.component_mul(x.w);
    angular_momentum.z = angular_momentum.z + f.h_z;
    let mut moment = f.tau.sub(x.w.cross(angular_momentum));
    if let Some((a, b)) = u.torque_ab {
        moment = moment.sub(a.component_mul(v_air_body));
        moment = moment.sub(b.component_mul(x.w));
    }
    Body { v: v_dot, q: q_dot, w: moment.component_div(u.inertia) }
}
