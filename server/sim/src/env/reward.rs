//! The reward of a step (gym-pybullet-drones' `_computeReward`). Change the reward here.

use crate::plant::State;
use crate::scenario::RewardWeights;
use crate::trajectory::FlatOutput;

/// The reward of one control step, weights `w`:
/// r = -(w_p |e_p| + w_v |e_v| + w_e |a|^2 + w_s |a - a_prev|^2), less `w.crash` on the step
/// that crashed. The errors are of the true state `s` after the step against the reference
/// `flat` at that time; `a` is the clipped action and `a_prev` the previous one.
pub(crate) fn reward(
    w: &RewardWeights,
    s: &State,
    flat: &FlatOutput,
    a: &[f32; 4],
    a_prev: &[f32; 4],
    crashed: bool,
) -> f64 {
    let e_p = (s.p - flat.p).norm();
    let e_v = (s.v - flat.v).norm();
    let norm2 = |x: &[f32; 4]| x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>();
    let da: [f32; 4] = std::array::from_fn(|i| a[i] - a_prev[i]);
    let mut reward = -(w.position * e_p + w.velocity * e_v + w.effort * norm2(a) + w.smoothness * norm2(&da));
    if crashed {
        reward -= w.crash;
    }
    reward
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Vec3;

    #[test]
    fn each_weight_scales_its_own_term() {
        let w = RewardWeights { position: 1.0, velocity: 10.0, effort: 100.0, smoothness: 1000.0, crash: 50.0 };
        let flat = FlatOutput::default();
        let mut s = State::at_rest(Vec3::new(3.0, 4.0, 0.0), 1.0);
        s.v = Vec3::new(0.0, 0.0, 0.5);
        let (a, prev) = ([0.5, 0.0, 0.0, 0.0], [0.0, 0.0, 0.25, 0.0]);
        // |e_p| = 5, |e_v| = 0.5, |a|^2 = 0.25, |a - a_prev|^2 = 0.3125.
        let expected = -(5.0 + 10.0 * 0.5 + 100.0 * 0.25 + 1000.0 * 0.3125);
        assert_eq!(reward(&w, &s, &flat, &a, &prev, false), expected);
        assert_eq!(reward(&w, &s, &flat, &a, &prev, true), expected - 50.0);
        assert_eq!(reward(&w, &State::at_rest(Vec3::zeros(), 1.0), &flat, &[0.0; 4], &[0.0; 4], false), 0.0);
    }
}
