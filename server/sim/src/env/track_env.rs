//! One tracking environment: a scenario's flight stepped by actions at the control rate.
//! The episode loop lives here; the action mapping, observation, reward and info each have
//! their own module.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::control::{ControlOutput, RateCommand};
use crate::env::action::action_space;
use crate::env::info::{self, StepInfo};
use crate::env::memory::{ObsMemory, Snapshot};
use crate::env::observation::{ObsInputs, ObsLayout, observation_space};
use crate::env::spaces::BoxSpace;
use crate::env::{action, randomize, reward};
use crate::flight::{Flight, StepRecord};
use crate::scenario::{EnvSpec, Scenario};
use crate::trajectory::FlatOutput;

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
    /// The past observations and error integral (`[env] history_steps`, `integral_tau`).
    memory: ObsMemory,
}

impl TrackEnv {
    /// An environment over `scenario`, its episode stream seeded with `seed`. Call `reset`
    /// before `step`.
    pub fn new(scenario: Arc<Scenario>, seed: u64) -> Self {
        let spec = scenario.env().clone();
        let obs_len = ObsLayout::new(&spec).len();
        let memory = ObsMemory::new(&spec, 1.0 / scenario.control_hz());
        Self {
            memory,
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
        randomize::start_episode(&self.scenario, &mut self.rng, &mut self.flight);
        self.last_action = [0.0; 4];
        self.steps = 0;
        let flat = self.flight.reference_now();
        self.observe(&flat, obs, true);
        StepInfo::now(&self.flight, &flat)
    }

    /// Advances one control step with `action` (each element in [-1, 1]; values outside are
    /// clipped; the caller rejects non-finite values).
    pub fn step(&mut self, action: &[f32; 4], obs: &mut [f32]) -> StepResult {
        let (a, cmd) = self.command(action);
        self.last_record = Some(self.flight.apply(cmd));
        self.finish(a, cmd, obs)
    }

    /// `x.step(ax, obs_x)` and `y.step(ay, obs_y)`, bit for bit, with the two flights' plants
    /// stepped in lockstep where they can be (`Flight::apply_pair`).
    pub fn step_pair(
        x: &mut TrackEnv,
        y: &mut TrackEnv,
        actions: [&[f32; 4]; 2],
        obs: [&mut [f32]; 2],
    ) -> [StepResult; 2] {
        let [ax, ay] = actions;
        let [obs_x, obs_y] = obs;
        let ((a1, c1), (a2, c2)) = (x.command(ax), y.command(ay));
        let (r1, r2) = Flight::apply_pair(&mut x.flight, &mut y.flight, c1, c2);
        x.last_record = Some(r1);
        y.last_record = Some(r2);
        [x.finish(a1, c1, obs_x), y.finish(a2, c2, obs_y)]
    }

    /// The clipped action and the rate command it makes on top of the nominal one.
    fn command(&mut self, action: &[f32; 4]) -> ([f32; 4], RateCommand) {
        let a = action::clip(action);
        let nominal = match self.pending {
            Some(p) => p,
            None => self.flight.observe().1,
        };
        (a, action::rate_command(&self.spec, &self.scenario.plant().vehicle, &a, &nominal.command))
    }

    /// After the flight's step under `cmd` from the clipped action `a`: reward, flags, the
    /// next observation.
    fn finish(&mut self, a: [f32; 4], cmd: RateCommand, obs: &mut [f32]) -> StepResult {
        self.steps += 1;

        let flat = self.flight.reference_now();
        let terminated = self.flight.crashed().is_some();
        let w = &self.spec.reward;
        let reward = reward::reward(w, self.flight.plant().state(), &flat, &a, &self.last_action, terminated) as f32;
        self.last_action = a;
        self.last_reward = reward;
        self.observe(&flat, obs, false);
        StepResult {
            reward,
            terminated,
            truncated: !terminated && self.steps >= self.max_steps,
            info: StepInfo { command: info::command(&cmd), ..StepInfo::now(&self.flight, &flat) },
        }
    }

    /// Draws the estimate and the nominal command, and writes the observation; `flat` is the
    /// reference now, `first` says it is an episode's first observation.
    fn observe(&mut self, flat: &FlatOutput, obs: &mut [f32], first: bool) {
        let (est, nominal) = self.flight.observe();
        self.pending = Some(nominal);
        let now = Snapshot { pos_err: est.p - flat.p, vel_err: est.v - flat.v, last_action: self.last_action };
        if first {
            self.memory.start(&now);
        }
        self.memory.integrate(&now);
        let inputs = ObsInputs {
            est: &est,
            flat,
            reference: self.flight.reference(),
            t: self.flight.time(),
            last_action: &self.last_action,
            nominal: &nominal.command,
            memory: &self.memory,
        };
        ObsLayout::new(&self.spec).write(&inputs, obs);
        self.memory.push(&now);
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
