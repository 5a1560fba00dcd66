//! What one env of a scenario costs, so that a server can cap a request before building it.
//! [`Scenario::cost`] itself is computed in `env::cost`, which knows what an env holds, so
//! that the scenario does not depend on its runtime consumer.

use super::Scenario;

/// The work and memory of one env of a scenario. A server multiplies each by the number of
/// envs a request asks for and compares the product against its caps. Validation already
/// bounds every field (`scenario::bounds`); these are the actual values for this scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScenarioCost {
    /// Physics steps per env step (per control step): each is one rate-loop tick, one mixer
    /// call and one RK4 step with four rate evaluations, the unit of an env step's CPU time.
    /// Exactly the count `Plant::advance` runs, `round(plant.rate_loop.rate_hz /
    /// controller.rate_hz)`, at least 1. At most
    /// [`PHYSICS_STEPS_PER_CONTROL_STEP`](super::bounds::PHYSICS_STEPS_PER_CONTROL_STEP).
    pub physics_steps_per_control_step: u64,
    /// Control steps in one episode, warm-up included: the step at which an env truncates
    /// (`Scenario::total_steps`). At most
    /// [`CONTROL_STEPS_PER_EPISODE`](super::bounds::CONTROL_STEPS_PER_EPISODE).
    pub control_steps_per_episode: u64,
    /// Bytes one env holds while it lives, an estimate that errs high: its `TrackEnv` with
    /// the flight and plant inline, its copy of the observation horizons, its observation
    /// memory (`[env] history_steps`), the sinusoids of a
    /// random trajectory, the latency queue at its largest (the randomised latency's top
    /// included), and its rows of the batch's output buffers. Not counted: the scenario
    /// itself, which all envs of a batch share, and the allocator's own overhead.
    pub bytes_per_env: u64,
}

impl Scenario {
    /// Physics steps one env step runs: `round(plant.rate_loop.rate_hz / controller.rate_hz)`,
    /// at least 1 (see [`ScenarioCost::physics_steps_per_control_step`]). Multiplied by the
    /// number of envs, it is the CPU cost of one step request in RK4 steps.
    pub fn physics_steps_per_control_step(&self) -> u64 {
        crate::plant::physics_steps(1.0 / self.control_hz, self.plant.rate_loop.rate_hz) as u64
    }
}
