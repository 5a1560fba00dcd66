//! Latency compensation by forward prediction, as the paper's flights did it: "We compensate
//! for an average latency of the perception and control pipeline of 32 ms" (P §VII-A). The
//! paper's public control stack (`rpg_quadrotor_common`, its `state_predictor`) does this by
//! integrating the latest state estimate forward over the compensated latency with the
//! commands already sent, each assumed to act that latency after it was sent; the controller
//! then flies the predicted state against the reference at the predicted time.
//!
//! The prediction model is the stack's: thrust along z_B and gravity, first-order thrust and
//! body-rate responses, no drag, explicit Euler steps of 1 ms. What it leaves out (drag, the
//! true latency's difference from the compensated one, the estimate's own delay) is error the
//! real flights had too.

use std::collections::VecDeque;

use crate::control::{Estimate, RateCommand};
use crate::frames::{GRAVITY, Quat, Vec3, z_world};

/// Integration step of the prediction, s (the stack's default `integration_step_size`).
const STEP: f64 = 0.001;
/// Time constant of the predicted thrust response, s: the vehicle's motor time constant
/// (`docs/plant.md`, Vehicle).
pub const THRUST_TIME_CONSTANT: f64 = 0.033;
/// Time constant of the predicted body-rate response, s: the rate loop's, (1 + K_d) / K_p with
/// its default gains (`docs/checks.md#every-plant-effect-has-a-test`).
pub const RATE_TIME_CONSTANT: f64 = 0.0433;

/// The commands sent within the compensated latency, and the prediction over it.
#[derive(Debug, Clone)]
pub struct Predictor {
    horizon: f64,
    /// (expected execution time, command), oldest first; the first is in effect at the
    /// latest prediction's start.
    queue: VecDeque<(f64, RateCommand)>,
}

impl Predictor {
    /// A predictor over `horizon` s (the compensated latency).
    pub fn new(horizon: f64) -> Self {
        Self { horizon, queue: VecDeque::new() }
    }

    /// The compensated latency, s.
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// Forgets the commands sent; `cmd` is in effect from `t` on.
    pub fn reset(&mut self, t: f64, cmd: RateCommand) {
        self.queue.clear();
        self.queue.push_back((t - self.horizon, cmd));
    }

    /// Records `cmd`, sent at time `t`: it is expected to act at `t + horizon`.
    pub fn send(&mut self, t: f64, cmd: RateCommand) {
        self.queue.push_back((t + self.horizon, cmd));
    }

    /// `est`, taken as the state at time `t`, predicted to `t + horizon`.
    pub fn predict(&mut self, est: &Estimate, t: f64) -> Estimate {
        // Drop commands superseded before t; the one in effect at t stays first.
        while self.queue.len() > 1 && self.queue[1].0 <= t + 1e-9 {
            self.queue.pop_front();
        }
        let Some(&(_, first)) = self.queue.front() else {
            return *est;
        };
        let (mut p, mut v, mut q, mut w) = (est.p, est.v, est.q, est.w);
        let mut thrust = first.c_cmd;
        let end = t + self.horizon;
        let mut now = t;
        let mut i = 0;
        while now < end - 1e-12 {
            // The command in effect at `now`, and when the next one takes over.
            while i + 1 < self.queue.len() && self.queue[i + 1].0 <= now + 1e-12 {
                i += 1;
            }
            let cmd = self.queue[i].1;
            let until = self.queue.get(i + 1).map_or(end, |(due, _)| due.min(end));
            let dt = STEP.min(until - now).max(1e-12);
            // The stack's `dynamics`: first-order thrust and rates, then attitude, velocity,
            // position.
            thrust += (1.0 - (-dt / THRUST_TIME_CONSTANT).exp()) * (cmd.c_cmd - thrust);
            w += (1.0 - (-dt / RATE_TIME_CONSTANT).exp()) * (cmd.w_des - w);
            q *= Quat::from_scaled_axis(w * dt);
            v += (q * Vec3::new(0.0, 0.0, thrust) - GRAVITY * z_world()) * dt;
            p += v * dt;
            now += dt;
        }
        Estimate { p, v, q, w }
    }
}
