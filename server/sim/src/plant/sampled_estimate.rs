//! Effect (g): the state estimate comes from a motion-capture system that samples at a fixed
//! rate, and reaches the controller after a delay. The paper's flights used OptiTrack at
//! 200 Hz for the state the controller sees (P §VII-A). Between samples the controller sees
//! the last one delivered, so the estimate's age runs from `delay` to `delay + 1 / rate_hz`.
//! Noise (effect (e)) is drawn once per sample, as a camera system's is.

use std::collections::VecDeque;

use rand_chacha::ChaCha8Rng;

use crate::control::Estimate;
use crate::plant::{EstimateParams, NoiseParams, State, noise};

/// A tolerance on sample and delivery times against the rounding of the physics clock.
const EPS: f64 = 1e-9;

#[derive(Debug, Clone)]
pub(crate) struct SampledEstimate {
    period: f64,
    delay: f64,
    /// Time of the next sample, s.
    next_sample: f64,
    /// Samples taken and not yet delivered: (time taken, estimate).
    in_transit: VecDeque<(f64, Estimate)>,
    /// The last sample delivered: what the controller sees.
    delivered: Option<Estimate>,
}

impl SampledEstimate {
    /// `None` when the estimate is continuous and immediate (`rate_hz` 0 and no delay).
    pub fn new(params: &EstimateParams) -> Option<Self> {
        if params.rate_hz <= 0.0 && params.delay <= 0.0 {
            return None;
        }
        let period = if params.rate_hz > 0.0 { 1.0 / params.rate_hz } else { 0.0 };
        Some(Self { period, delay: params.delay, next_sample: 0.0, in_transit: VecDeque::new(), delivered: None })
    }

    /// Starts at time `t` as if the vehicle had been in `state` for longer than the delay: the
    /// controller sees `state` (noisy) at once.
    pub fn reset(&mut self, state: &State, t: f64, noise: &NoiseParams, rng: &mut ChaCha8Rng) {
        self.in_transit.clear();
        // The sample at `t` is taken and delivered at once; the next one is a period later.
        self.delivered = Some(noise::estimate(state, noise, rng));
        self.next_sample = t + self.period;
    }

    /// Takes a sample of `state` at time `t` when one is due, and delivers those whose delay
    /// has passed. Called after every physics step with the new state and time.
    pub fn update(&mut self, state: &State, t: f64, noise: &NoiseParams, rng: &mut ChaCha8Rng) {
        if t + EPS >= self.next_sample {
            self.in_transit.push_back((t, noise::estimate(state, noise, rng)));
            // With no rate, sample every physics step.
            self.next_sample = if self.period > 0.0 { self.next_sample + self.period } else { t };
            if self.next_sample + EPS < t {
                self.next_sample = t + self.period;
            }
        }
        while let Some((taken, est)) = self.in_transit.front() {
            if taken + self.delay > t + EPS {
                break;
            }
            self.delivered = Some(*est);
            self.in_transit.pop_front();
        }
    }

    /// What the controller sees now.
    pub fn current(&self) -> Option<Estimate> {
        self.delivered
    }
}
