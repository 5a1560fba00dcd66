//! One tracking environment: a scenario's flight stepped by actions at the control rate.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::control::{ControlOutput, RateCommand};
use crate::env::spaces::{BoxSpace, action_space, observation_space};
use crate::env::{ActionMode, AttitudeRepr, EnvSpec, randomize};
use crate::flight::{Flight, StepRecord};
use crate::scenario::Scenario;

/// Names of the privileged-truth entries in `info` (for asymmetric critics).
pub const PRIVILEGED_NAMES: [&str; 10] =
    ["mass", "drag_x", "drag_y", "drag_z", "kh", "motor_time_constant", "latency", "wind_x", "wind_y", "wind_z"];

/// Per-step information besides observation and reward. No wall-clock values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Simulated time after the step, s.
    pub t: f32,
    /// True |E_p| after the step, m.
    pub e_p: f32,
    /// 0 no crash, 1 ground, 2 out of bounds, 3 position error, 4 diverged.
    pub crash: u8,
    /// True plant parameters and wind, in `PRIVILEGED_NAMES` order.
    pub privileged: [f32; 10],
    /// The rate command sent to the plant in the step: (c_cmd m/s^2, w_des x, y, z rad/s),
    /// after the action's residual or ctbr mapping (in `none` mode the baseline's), so that
    /// clients can measure control effort in every action mode. It is the command as sent:
    /// latency, the rate loop and mixer saturation act on it afterwards. Zero after
    /// a reset (no step taken). In same-step autoreset, where the ending step's other fields
    /// describe the new episode, this one stays the ending step's own command.
    pub command: [f32; 4],
}

/// What one step returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepResult {
    /// Reward of this step.
    pub reward: f32,
    /// The flight crashed.
    pub terminated: bool,
    /// The episode reached the scenario's end.
    pub truncated: bool,
    /// Extra information.
    pub info: StepInfo,
}

/// A single environment over one scenario.
#[derive(Debug, Clone)]
pub struct TrackEnv {
    scenario: Arc<Scenario>,
    spec: EnvSpec,
    flight: Flight,
    rng: ChaCha8Rng,
    last_action: [f32; 4],
    /// The baseline's output for the estimate the last observation showed.
    pending: Option<ControlOutput>,
    steps: usize,
    max_steps: usize,
    obs_len: usize,
    last_record: Option<StepRecord>,
    last_reward: f32,
}

impl TrackEnv {
    /// An environment over `scenario`, its episode stream seeded with `seed`. Call `reset`
    /// before `step`.
    pub fn new(scenario: Arc<Scenario>, seed: u64) -> Self {
        let spec = scenario.env().clone();
        let obs_len = observation_space(&spec).len();
        Self {
            flight: scenario.flight(),
            max_steps: scenario.total_steps(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            scenario,
            spec,
            last_action: [0.0; 4],
            pending: None,
            steps: 0,
            obs_len,
            last_record: None,
            last_reward: 0.0,
        }
    }

    /// The observation space.
    pub fn observation_space(&self) -> BoxSpace {
        observation_space(&self.spec)
    }

    /// The action space.
    pub fn action_space(&self) -> BoxSpace {
        action_space(self.spec.action_mode)
    }

    /// Length of the flat observation.
    pub fn observation_len(&self) -> usize {
        self.obs_len
    }

    /// The scenario this env was made from (before its episode's randomisation).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The flight (for viewers and tests).
    pub fn flight(&self) -> &Flight {
        &self.flight
    }

    /// Starts an episode. `seed` restarts the episode stream; without it the stream goes on.
    /// Randomised parameters are drawn from the stream, so the first seed fixes everything.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> StepInfo {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let r = &self.spec.randomize;
        let plant = randomize::plant(self.scenario.plant(), r, &mut self.rng);
        let (path, path_seed) = randomize::path(self.scenario.path(), r, &mut self.rng);
        let built = match path_seed {
            Some(s) => path.build_with_seed(self.scenario.heading(), s),
            None => path.build(self.scenario.heading()),
        };
        // The scenario validated its path; a randomised copy that fails (a scale making a
        // value invalid) falls back to the scenario's own reference.
        self.flight.set_reference(built.unwrap_or_else(|_| self.scenario.reference().clone()));
        self.flight.set_plant(plant);
        let noise_seed = self.rng.random::<u64>();
        self.flight.reset(noise_seed);
        self.last_action = [0.0; 4];
        self.steps = 0;
        self.observe(obs);
        self.info()
    }

    /// Advances one control step with `action` (each element in [-1, 1]; values outside are
    /// clipped; the caller rejects non-finite values).
    pub fn step(&mut self, action: &[f32; 4], obs: &mut [f32]) -> StepResult {
        let a = action.map(|x| x.clamp(-1.0, 1.0));
        let nominal = match self.pending {
            Some(p) => p,
            None => self.flight.observe().1,
        };
        let cmd = self.command(&a, &nominal.command);
        self.last_record = Some(self.flight.apply(cmd));
        let command = [cmd.c_cmd, cmd.w_des.x, cmd.w_des.y, cmd.w_des.z].map(|x| x as f32);
        self.steps += 1;

        let s = *self.flight.plant().state();
        let flat = self.flight.reference_now();
        let e_p = (s.p - flat.p).norm();
        let e_v = (s.v - flat.v).norm();
        let w = &self.spec.reward;
        let norm2 = |x: &[f32; 4]| x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>();
        let da: [f32; 4] = std::array::from_fn(|i| a[i] - self.last_action[i]);
        let mut reward = -(w.position * e_p + w.velocity * e_v + w.effort * norm2(&a) + w.smoothness * norm2(&da));
        let terminated = self.flight.crashed().is_some();
        if terminated {
            reward -= w.crash;
        }
        self.last_action = a;
        self.last_reward = reward as f32;
        self.observe(obs);
        StepResult {
            reward: reward as f32,
            terminated,
            truncated: !terminated && self.steps >= self.max_steps,
            info: StepInfo { command, ..self.info() },
        }
    }

    /// The rate command for action `a` given the baseline's `nominal` command.
    fn command(&self, a: &[f32; 4], nominal: &RateCommand) -> RateCommand {
        let a = a.map(f64::from);
        match self.spec.action_mode {
            ActionMode::None => *nominal,
            ActionMode::Residual => {
                let b = &self.spec.residual;
                RateCommand {
                    c_cmd: nominal.c_cmd + a[0] * b.collective,
                    w_des: nominal.w_des
                        + crate::frames::Vec3::new(a[1] * b.rates[0], a[2] * b.rates[1], a[3] * b.rates[2]),
                    w_dot_des: nominal.w_dot_des,
                }
            }
            ActionMode::Ctbr => {
                let v = &self.scenario.plant().vehicle;
                let (lo, hi) = (v.collective_min(), v.collective_max());
                let r = &self.spec.ctbr.rates;
                RateCommand {
                    c_cmd: lo + 0.5 * (a[0] + 1.0) * (hi - lo),
                    w_des: crate::frames::Vec3::new(a[1] * r[0], a[2] * r[1], a[3] * r[2]),
                    w_dot_des: crate::frames::Vec3::zeros(),
                }
            }
        }
    }

    /// Draws the estimate and the nominal command, and writes the observation.
    fn observe(&mut self, obs: &mut [f32]) {
        let (est, nominal) = self.flight.observe();
        self.pending = Some(nominal);
        let flat = self.flight.reference_now();
        let t = self.flight.time();
        let mut k = 0;
        let mut put = |x: f64| {
            obs[k] = x as f32;
            k += 1;
        };
        (est.p - flat.p).iter().for_each(|x| put(*x));
        (est.v - flat.v).iter().for_each(|x| put(*x));
        let r = est.q.to_rotation_matrix().into_inner();
        let cols = match self.spec.attitude {
            AttitudeRepr::RotationMatrix => 3,
            AttitudeRepr::SixD => 2,
        };
        for row in 0..3 {
            for col in 0..cols {
                put(r[(row, col)]);
            }
        }
        est.w.iter().for_each(|x| put(*x));
        for h in &self.spec.horizons {
            let ahead = self.flight.reference().sample(t + h).p - est.p;
            ahead.iter().for_each(|x| put(*x));
        }
        self.last_action.iter().for_each(|x| put(f64::from(*x)));
        if self.spec.action_mode == ActionMode::Residual {
            put(nominal.command.c_cmd);
            nominal.command.w_des.iter().for_each(|x| put(*x));
        }
        debug_assert_eq!(k, self.obs_len);
    }

    /// The info of the current state; `command` is zero (a step fills it in).
    fn info(&self) -> StepInfo {
        let plant = self.flight.plant();
        let p = plant.params();
        let s = plant.state();
        let wind = plant.wind_velocity();
        let crash = match self.flight.crashed() {
            None => 0,
            Some(crate::Crash::Ground) => 1,
            Some(crate::Crash::OutOfBounds) => 2,
            Some(crate::Crash::PositionError) => 3,
            Some(crate::Crash::Diverged) => 4,
        };
        let privileged = [
            p.vehicle.mass,
            p.drag[0],
            p.drag[1],
            p.drag[2],
            p.kh,
            p.vehicle.motor_time_constant,
            p.latency,
            wind.x,
            wind.y,
            wind.z,
        ]
        .map(|x| x as f32);
        StepInfo {
            t: plant.time() as f32,
            e_p: (s.p - self.flight.reference_now().p).norm() as f32,
            crash,
            privileged,
            command: [0.0; 4],
        }
    }

    /// The record of the last step taken (state and command at its start) and its reward;
    /// kept across a reset so that an episode's last step can still be logged. `None` before
    /// the first step.
    pub fn last_step(&self) -> Option<(StepRecord, f32)> {
        self.last_record.map(|r| (r, self.last_reward))
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether the current episode has ended (crash or end of scenario).
    pub fn done(&self) -> bool {
        self.flight.crashed().is_some() || self.steps >= self.max_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(action_mode: &str) -> Arc<Scenario> {
        let text = format!(
            "name = \"t\"\n[run]\nduration = 1.0\n[trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n\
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
