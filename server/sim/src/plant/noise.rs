//! Effect (e): the state estimate the controller sees is the truth plus Gaussian noise.

use rand_chacha::ChaCha8Rng;

use crate::control::Estimate;
use crate::frames::Quat;
use crate::plant::{NoiseParams, State, wind::normal3};

pub(crate) fn estimate(state: &State, noise: &NoiseParams, rng: &mut ChaCha8Rng) -> Estimate {
    let mut est = Estimate { p: state.p, v: state.v, q: state.q, w: state.w };
    if *noise == NoiseParams::default() {
        return est;
    }
    est.p += noise.position * normal3(rng);
    est.v += noise.velocity * normal3(rng);
    est.q = state.q * Quat::from_scaled_axis(noise.attitude * normal3(rng));
    est.w += noise.rate * normal3(rng);
    est
}
