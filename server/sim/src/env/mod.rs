//! The simulation as a reinforcement-learning environment (no network code): observation,
//! action modes, reward, episode end, domain randomisation, and batches of envs.

mod batch;
mod config;
mod randomize;
mod spaces;
mod track_env;

pub(crate) use batch::batch_bytes_per_env;
pub use batch::{AutoresetMode, BatchOutput, EnvError, TrackEnvBatch};
pub use config::{ActionMode, AttitudeRepr, CtbrLimits, EnvSpec, Randomize, ResidualBounds, RewardWeights};
pub use spaces::{BoxSpace, action_space, observation_space};
pub use track_env::{PRIVILEGED_NAMES, StepInfo, StepResult, TrackEnv};
