//! [`Scenario::cost`]: the bytes one env holds come from the env's own types and observation
//! layout, so the computation lives here, with them, and the scenario module (the data)
//! keeps only the [`ScenarioCost`] it returns.

use crate::env::batch::batch_bytes_per_env;
use crate::env::observation::ObsLayout;
use crate::scenario::{Scenario, ScenarioCost};
use crate::trajectory::PathSpec;

impl Scenario {
    /// The work and memory of one env of this scenario (see [`ScenarioCost`]).
    pub fn cost(&self) -> ScenarioCost {
        let obs_len = ObsLayout::new(self.env()).len();
        let horizons = self.env().horizons.len() * size_of::<f64>();
        let sinusoids = match &self.path() {
            PathSpec::Random(spec) => 3 * spec.terms * crate::trajectory::RANDOM_TERM_BYTES,
            PathSpec::Hover(_) | PathSpec::Circle(_) | PathSpec::Lemniscate(_) => 0,
        };
        let latency = self.env().randomize.latency.map_or(self.plant().latency, |[_, hi]| hi.max(self.plant().latency));
        let queue = crate::plant::latency_queue_bytes(latency, self.control_hz());
        let memory = crate::env::memory::ObsMemory::heap_bytes(self.env());
        let bytes = batch_bytes_per_env(obs_len) + horizons + sinusoids + queue + memory;
        ScenarioCost {
            physics_steps_per_control_step: self.physics_steps_per_control_step(),
            control_steps_per_episode: self.total_steps() as u64,
            bytes_per_env: bytes as u64,
        }
    }
}
