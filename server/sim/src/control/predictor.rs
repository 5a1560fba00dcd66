//! Latency compensation by forward prediction, as the paper's flights did it: "We compensate
//! for an average latency of the perception and control pipeline of 32 ms" (P §VII-A). The
//! paper's public control stack (`rpg_quadrotor_common`, its `state_predictor`) does this by
//! integrating the latest state estimate forward over the compensated latency with the
//! commands already sent, each assumed to act that latency after it was sent; the controller
//! then flies the predicted state against the reference at the predicted time.
//!
//! The prediction model is the controller's own (docs/plant.md#latency-compensation): P (1)–(3)
//! and (5) with the drag D and the k_h it believes, so that what it predicts is what its own
//! feed-forward assumes, and the vehicle's response to a command as the scenario sets it up:
//! the motors' first-order lag and the rate loop's first-order response per axis. It starts
//! from the estimate and from the thrust that the commands already in effect have built up
//! (the thrust is not measured, so the predictor runs the motor model over the commands as
//! they take effect). quadzen's first predictor followed the stack's model (thrust and
//! gravity, no drag, no k_h), started the thrust at the command and gave all three rates one
//! time constant; with drag compensation on, its prediction disagreed with the controller's
//! feed-forward and made the drag-aware controller worse than no compensation (issue 26).

use std::collections::VecDeque;

use crate::control::{DragCoefficients, Estimate, RateCommand};
use crate::frames::{GRAVITY, Mat3, Quat, Vec3, z_world};
use crate::plant::{Actuation, PlantParams};

/// Longest integration step of the prediction, s (the stack's `integration_step_size`).
const STEP: f64 = 0.001;

/// How the vehicle answers a command held constant: the believed first-order responses of its
/// thrust and of its body rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Time constant of the collective thrust's response to c_cmd, s: the motors' tau_m; 0 for
    /// thrust that follows its command at once.
    pub thrust_time_constant: f64,
    /// Bandwidth of each body rate's response to w_des, (roll, pitch, yaw), 1/s: the inverse
    /// of its time constant; 0 for rates that only the feed-forward w'_des moves.
    pub rate_bandwidth: Vec3,
}

impl Response {
    /// The response of `plant`'s motors and rate loop as its scenario sets them up.
    ///
    /// The rate loop (`plant/rate_loop.rs`) commands
    /// J w' = J (K_p (w_des - w) + K_d (w'_des - w') + w'_des), plus w x J w, which cancels the
    /// rigid body's own in P (4) (tau_g, A and B neglected). So
    /// (1 + K_d)(w' - w'_des) = K_p (w_des - w): each rate relaxes towards
    /// w_des with bandwidth K_p / (1 + K_d) while w'_des drives it on. With the default gains
    /// that is a time constant of 43 ms in roll and pitch and 100 ms in yaw. The ideal plant's
    /// continuous loop has no K_d and no motors.
    pub fn of(plant: &PlantParams) -> Self {
        let kp = Vec3::from(plant.rate_loop.kp);
        let (kd, thrust_time_constant) = match plant.actuation {
            Actuation::Rotors => {
                (Vec3::from(plant.rate_loop.kd), if plant.motor_lag { plant.vehicle.motor_time_constant } else { 0.0 })
            }
            Actuation::Ideal => (Vec3::zeros(), 0.0),
        };
        Self { thrust_time_constant, rate_bandwidth: kp.component_div(&kd.add_scalar(1.0)) }
    }

    /// The mass-normalised thrust `s` seconds after `c0` under a held command `c_cmd`.
    fn thrust(&self, c0: f64, c_cmd: f64, s: f64) -> f64 {
        let tau = self.thrust_time_constant;
        if tau > 0.0 { c_cmd + (c0 - c_cmd) * (-s / tau).exp() } else { c_cmd }
    }

    /// The body rates `s` seconds after `w0` under a held command: w' = w'_des + a (w_des - w)
    /// per axis, in closed form.
    fn rates(&self, w0: &Vec3, cmd: &RateCommand, s: f64) -> Vec3 {
        Vec3::from_fn(|i, _| {
            let (a, w_dot) = (self.rate_bandwidth[i], cmd.w_dot_des[i]);
            if a > 0.0 {
                let settled = cmd.w_des[i] + w_dot / a;
                settled + (w0[i] - settled) * (-a * s).exp()
            } else {
                w0[i] + w_dot * s
            }
        })
    }
}

/// The commands sent within the compensated latency, and the prediction over it.
#[derive(Debug, Clone)]
pub struct Predictor {
    horizon: f64,
    /// The drag the controller believes, P (2), and its k_h, P (5).
    d: Mat3,
    kh: f64,
    response: Response,
    /// (expected execution time, command), oldest first; the first is in effect at the
    /// latest prediction's start.
    queue: VecDeque<(f64, RateCommand)>,
    /// The believed thrust without the k_h term (the motors' output), m/s^2, and when.
    thrust: Option<(f64, f64)>,
}

impl Predictor {
    /// A predictor over `horizon` s (the compensated latency) with the controller's drag
    /// model `drag` and the vehicle's `response`.
    pub fn new(horizon: f64, drag: &DragCoefficients, response: Response) -> Self {
        Self { horizon, d: drag.matrix(), kh: drag.kh, response, queue: VecDeque::new(), thrust: None }
    }

    /// The compensated latency, s.
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// Forgets the commands sent; `cmd` is in effect from `t` on, and the thrust has settled
    /// on it.
    pub fn reset(&mut self, t: f64, cmd: RateCommand) {
        self.queue.clear();
        self.queue.push_back((t - self.horizon, cmd));
        self.thrust = Some((t, cmd.c_cmd));
    }

    /// Records `cmd`, sent at time `t`: it is expected to act at `t + horizon`.
    pub fn send(&mut self, t: f64, cmd: RateCommand) {
        self.queue.push_back((t + self.horizon, cmd));
    }

    /// The command in effect at `now` (index into the queue, from `i` on) and when the next
    /// one takes over (at most `end`).
    fn segment(&self, mut i: usize, now: f64, end: f64) -> (usize, f64) {
        while i + 1 < self.queue.len() && self.queue[i + 1].0 <= now + 1e-12 {
            i += 1;
        }
        (i, self.queue.get(i + 1).map_or(end, |(due, _)| due.min(end)))
    }

    /// Runs the believed thrust on to `t` under the commands in effect until then.
    fn thrust_at(&mut self, t: f64) -> f64 {
        let (mut now, mut c) = self.thrust.unwrap_or((t, self.queue.front().map_or(0.0, |(_, cmd)| cmd.c_cmd)));
        let mut i = 0;
        while now < t - 1e-12 {
            let (k, until) = self.segment(i, now, t);
            i = k;
            c = self.response.thrust(c, self.queue[i].1.c_cmd, until - now);
            now = until;
        }
        self.thrust = Some((now.max(t), c));
        c
    }

    /// `est`, taken as the state at time `t`, predicted to `t + horizon`.
    pub fn predict(&mut self, est: &Estimate, t: f64) -> Estimate {
        if self.queue.is_empty() {
            return *est;
        }
        let mut c = self.thrust_at(t);
        // Drop commands superseded before t; the one in effect at t stays first.
        while self.queue.len() > 1 && self.queue[1].0 <= t + 1e-9 {
            self.queue.pop_front();
        }
        let (mut p, mut v, mut q, mut w) = (est.p, est.v, est.q, est.w);
        let end = t + self.horizon;
        let (mut now, mut i) = (t, 0);
        while now < end - 1e-12 {
            let (k, until) = self.segment(i, now, end);
            i = k;
            let cmd = self.queue[i].1;
            let h = STEP.min(until - now).max(1e-12);
            (p, v, q) = self
                .rk4_step(&p, &v, &q, h, |s| (self.response.thrust(c, cmd.c_cmd, s), self.response.rates(&w, &cmd, s)));
            c = self.response.thrust(c, cmd.c_cmd, h);
            w = self.response.rates(&w, &cmd, h);
            now += h;
        }
        Estimate { p, v, q, w }
    }

    /// One RK4 step of P (1)–(3), (5) of length `h`, with the thrust (without k_h) and the
    /// body rates `s` into the step given by `inputs`.
    fn rk4_step(
        &self,
        p: &Vec3,
        v: &Vec3,
        q: &Quat,
        h: f64,
        inputs: impl Fn(f64) -> (f64, Vec3),
    ) -> (Vec3, Vec3, Quat) {
        let q0 = q.into_inner();
        let f = |s: f64, v: &Vec3, q: &nalgebra::Quaternion<f64>| {
            let (c_motors, w) = inputs(s);
            let r = Quat::new_normalize(*q).to_rotation_matrix().into_inner();
            let (x_b, y_b, z_b) = (r.column(0), r.column(1), r.column(2));
            let v_h = v.dot(&(x_b + y_b));
            let c = c_motors + self.kh * v_h * v_h; // P (5)
            let v_dot = -GRAVITY * z_world() + c * z_b - r * (self.d * (r.transpose() * v)); // P (2)
            let q_dot = q * nalgebra::Quaternion::from_imag(w) * 0.5; // P (3)
            (*v, v_dot, q_dot)
        };
        let (k1p, k1v, k1q) = f(0.0, v, &q0);
        let (k2p, k2v, k2q) = f(0.5 * h, &(v + 0.5 * h * k1v), &(q0 + k1q * (0.5 * h)));
        let (k3p, k3v, k3q) = f(0.5 * h, &(v + 0.5 * h * k2v), &(q0 + k2q * (0.5 * h)));
        let (k4p, k4v, k4q) = f(h, &(v + h * k3v), &(q0 + k3q * h));
        let sixth = h / 6.0;
        (
            p + sixth * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
            v + sixth * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
            Quat::new_normalize(q0 + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * sixth),
        )
    }
}
