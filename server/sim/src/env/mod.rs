//! The simulation as a reinforcement-learning environment (no network code): observation,
//! action modes, reward, episode end, domain randomisation, and batches of envs.

mod action;
mod batch;
mod cost;
mod info;
mod memory;
mod observation;
mod randomize;
mod reward;
mod spaces;
mod track_env;

pub use action::action_space;
pub use batch::{AutoresetMode, BatchOutput, EnvError, TrackEnvBatch};
pub use info::{PRIVILEGED_NAMES, StepInfo};
pub use observation::{ObsLayout, ObsPart, observation_space};
pub use randomize::episode_flight;
pub use spaces::BoxSpace;
pub use track_env::{StepResult, TrackEnv};
