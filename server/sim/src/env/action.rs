//! Actions (gym-pybullet-drones' `_preprocessAction`): the action space per mode, and how an
//! action in [-1, 1]^4 becomes the rate command sent to the plant.

use crate::control::RateCommand;
use crate::env::spaces::BoxSpace;
use crate::frames::Vec3;
use crate::scenario::{ActionMode, EnvSpec};
use crate::vehicle::VehicleParams;

/// The action space: four elements in [-1, 1] whatever the mode.
pub fn action_space(mode: ActionMode) -> BoxSpace {
    let names: [&str; 4] = match mode {
        ActionMode::Residual => ["d_c_cmd", "d_w_x", "d_w_y", "d_w_z"],
        ActionMode::Ctbr => ["c_cmd", "w_x", "w_y", "w_z"],
        ActionMode::None => ["ignored_0", "ignored_1", "ignored_2", "ignored_3"],
    };
    BoxSpace { low: vec![-1.0; 4], high: vec![1.0; 4], names: names.iter().map(|s| s.to_string()).collect() }
}

/// The action clipped to [-1, 1] (the caller has rejected non-finite values).
pub(crate) fn clip(action: &[f32; 4]) -> [f32; 4] {
    action.map(|x| x.clamp(-1.0, 1.0))
}

/// The rate command for the clipped action `a`, given the baseline's `nominal` command for
/// the estimate the last observation showed. `vehicle` (the scenario's, not the episode's
/// randomised one) sets the collective range of `ctbr`.
pub(crate) fn rate_command(
    spec: &EnvSpec,
    vehicle: &VehicleParams,
    a: &[f32; 4],
    nominal: &RateCommand,
) -> RateCommand {
    let a = a.map(f64::from);
    match spec.action_mode {
        ActionMode::None => *nominal,
        ActionMode::Residual => {
            let b = &spec.residual;
            RateCommand {
                c_cmd: nominal.c_cmd + a[0] * b.collective,
                w_des: nominal.w_des + Vec3::new(a[1] * b.rates[0], a[2] * b.rates[1], a[3] * b.rates[2]),
                w_dot_des: nominal.w_dot_des,
            }
        }
        ActionMode::Ctbr => {
            let (lo, hi) = (vehicle.collective_min(), vehicle.collective_max());
            let r = &spec.ctbr.rates;
            RateCommand {
                c_cmd: lo + 0.5 * (a[0] + 1.0) * (hi - lo),
                w_des: Vec3::new(a[1] * r[0], a[2] * r[1], a[3] * r[2]),
                w_dot_des: Vec3::zeros(),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use crate::env::TrackEnv;
    use crate::scenario::Scenario;

    fn scenario(action_mode: &str) -> Arc<Scenario> {
        let text = format!(
            "name = \"t\"\n[episode]\nduration = 1.0\n[trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n\
             [env]\naction_mode = \"{action_mode}\"\n"
        );
        Arc::new(Scenario::from_toml(&text, "test").expect("valid"))
    }

    /// An action sweeping [-1, 1] differently per element, so every residual bound is used.
    fn action(k: usize) -> [f32; 4] {
        std::array::from_fn(|i| ((k * (i + 2)) as f32 * 0.31).sin())
    }

    #[test]
    fn residual_command_is_the_observed_nominal_plus_the_scaled_action() {
        let s = scenario("residual");
        let b = s.env().residual;
        let bounds = [b.collective, b.rates[0], b.rates[1], b.rates[2]];
        let mut env = TrackEnv::new(s, 3);
        let d = env.observation_len();
        let mut obs = vec![0.0; d];
        assert_eq!(env.reset(None, &mut obs).command, [0.0; 4], "no step taken yet");
        for k in 0..50 {
            // The last four entries are nominal_c_cmd, nominal_w_x..z: the baseline's command
            // for the estimate this observation shows, which the next step corrects.
            let nominal: [f32; 4] = std::array::from_fn(|i| obs[d - 4 + i]);
            let a = action(k);
            let command = env.step(&a, &mut obs).info.command;
            for i in 0..4 {
                let expected = f64::from(nominal[i]) + f64::from(a[i]) * bounds[i];
                // The nominal was rounded to f32 in the observation and the command after the
                // sum: at most half an f32 ulp each, and the tolerance allows twice that.
                let tol = f64::from(f32::EPSILON) * (f64::from(nominal[i].abs()) + expected.abs());
                assert!(
                    (f64::from(command[i]) - expected).abs() <= tol,
                    "step {k}, element {i}: command {} against nominal {} + {} x {}",
                    command[i],
                    nominal[i],
                    a[i],
                    bounds[i]
                );
            }
        }
    }

    #[test]
    fn none_mode_applies_exactly_the_baseline_command() {
        let s = scenario("none");
        let mut baseline = Vec::new();
        crate::fly(&s, |rec, _| baseline.push(rec.command));
        let mut env = TrackEnv::new(s.clone(), 0);
        let mut obs = vec![0.0; env.observation_len()];
        env.reset(Some(s.seed()), &mut obs);
        for (k, nominal) in baseline.iter().enumerate() {
            let command = env.step(&action(k), &mut obs).info.command;
            let expected = [nominal.c_cmd, nominal.w_des.x, nominal.w_des.y, nominal.w_des.z].map(|x| x as f32);
            assert_eq!(command, expected, "step {k}: the action must be ignored");
        }
    }
}
