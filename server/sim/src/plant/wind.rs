//! Effect (f): wind as a mean plus per-axis Ornstein–Uhlenbeck gusts.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::frames::Vec3;
use crate::plant::WindParams;

#[derive(Debug, Clone)]
pub(crate) struct Wind {
    mean: Vec3,
    std: Vec3,
    tau: f64,
    gust: Vec3,
    /// The step the factors below were computed for, s (NaN before the first), and the
    /// OU discretisation's exp(-dt / tau) and sqrt(1 - exp(-2 dt / tau)) for it.
    dt: f64,
    phi: f64,
    k: f64,
}

impl Wind {
    pub fn new(params: &WindParams) -> Self {
        Self {
            mean: Vec3::from(params.mean),
            std: Vec3::from(params.gust_std),
            tau: params.gust_time_constant,
            gust: Vec3::zeros(),
            dt: f64::NAN,
            phi: 0.0,
            k: 0.0,
        }
    }

    fn has_gusts(&self) -> bool {
        self.tau > 0.0 && self.std.iter().any(|s| *s > 0.0)
    }

    /// Draws the gust from its stationary distribution.
    pub fn reset(&mut self, rng: &mut ChaCha8Rng) {
        self.gust = if self.has_gusts() { self.std.component_mul(&normal3(rng)) } else { Vec3::zeros() };
    }

    /// Advances the gusts by `dt` with the exact discretisation of the OU process.
    pub fn advance(&mut self, dt: f64, rng: &mut ChaCha8Rng) {
        if self.has_gusts() {
            if dt != self.dt {
                self.dt = dt;
                self.phi = (-dt / self.tau).exp();
                self.k = (1.0 - self.phi * self.phi).sqrt();
            }
            self.gust = self.phi * self.gust + self.k * self.std.component_mul(&normal3(rng));
        }
    }

    /// The wind velocity now, world, m/s.
    #[inline]
    pub fn velocity(&self) -> Vec3 {
        self.mean + self.gust
    }
}

pub(crate) fn normal3(rng: &mut ChaCha8Rng) -> Vec3 {
    Vec3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal))
}
