//! The `[env]` section of a scenario: how the simulation is exposed as an RL environment.
//! These are data, validated beside their types; the `env` module is their runtime consumer.

use serde::{Deserialize, Serialize};

use super::Invalid;
use super::bounds as b;

/// How an action becomes a rate command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// Bounded corrections (dc_cmd, dw_des) added to the flatness controller's output; a zero
    /// action is exactly the baseline.
    #[default]
    Residual,
    /// Collective thrust and body rates directly, mapped from [-1, 1]^4 to the vehicle's limits.
    Ctbr,
    /// The baseline flies alone; the action is checked but ignored (for evaluation).
    None,
}

/// How the attitude appears in the observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttitudeRepr {
    /// The nine entries of R = world_from_body, row-major.
    #[default]
    RotationMatrix,
    /// The first two columns of R (Zhou et al. 2019's continuous 6D form).
    SixD,
}

/// Bounds of the residual action: a = 1 adds these.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResidualBounds {
    /// Largest correction of c_cmd, m/s^2.
    pub collective: f64,
    /// Largest correction of each body rate (x, y, z), rad/s.
    pub rates: [f64; 3],
}

impl Default for ResidualBounds {
    fn default() -> Self {
        Self { collective: 2.0, rates: [1.5, 1.5, 1.0] }
    }
}

/// Limits of the direct (`ctbr`) action; the collective spans the vehicle's thrust range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CtbrLimits {
    /// Largest body rate commanded (x, y, z), rad/s.
    pub rates: [f64; 3],
}

impl Default for CtbrLimits {
    fn default() -> Self {
        Self { rates: [10.0, 10.0, 5.0] }
    }
}

/// Reward weights, per control step: r = -(w_p |e_p| + w_v |e_v| + w_e |a|^2 + w_s |a - a_prev|^2)
/// - crash on the crashing step, with errors from the true state after the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Per metre of position error.
    pub position: f64,
    /// Per m/s of velocity error.
    pub velocity: f64,
    /// Per unit of squared action norm.
    pub effort: f64,
    /// Per unit of squared action change.
    pub smoothness: f64,
    /// Subtracted once when the flight crashes.
    pub crash: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self { position: 1.0, velocity: 0.05, effort: 0.01, smoothness: 0.01, crash: 50.0 }
    }
}

/// Domain randomisation, drawn per reset. Each range is `[lo, hi]`, uniform; absent is off.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomize {
    /// Scale of the vehicle mass.
    pub mass_scale: Option<[f64; 2]>,
    /// Scale of the true drag coefficients D.
    pub drag_scale: Option<[f64; 2]>,
    /// Scale of the true k_h.
    pub kh_scale: Option<[f64; 2]>,
    /// Motor time constant, s.
    pub motor_time_constant: Option<[f64; 2]>,
    /// Command latency, s.
    pub latency: Option<[f64; 2]>,
    /// Mean horizontal wind speed, m/s, in a uniformly random direction.
    pub wind_speed: Option<[f64; 2]>,
    /// Scale of the trajectory's speed (circle and lemniscate; ramps scale their maximum).
    pub speed_scale: Option<[f64; 2]>,
    /// Draw a new seed for a random trajectory at every reset. Default true.
    pub trajectory_seed: Option<bool>,
}

/// The `[env]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvSpec {
    /// `residual` (default), `ctbr` or `none`.
    pub action_mode: ActionMode,
    /// `rotation_matrix` (default) or `six_d`.
    pub attitude: AttitudeRepr,
    /// Look-ahead times of the reference samples in the observation, s.
    pub horizons: Vec<f64>,
    /// Past observations shown besides the current one (position and velocity errors and
    /// the last action), `history_stride` control steps apart; 0 (the default) shows none.
    #[serde(deserialize_with = "history_steps")]
    pub history_steps: usize,
    /// Control steps between two entries of the history; 1 shows every step.
    #[serde(deserialize_with = "history_stride")]
    pub history_stride: usize,
    /// Time constant tau (s) of the leaky integral of the position error in the
    /// observation; 0 (the default) leaves it out.
    pub integral_tau: f64,
    /// Residual action bounds.
    pub residual: ResidualBounds,
    /// Direct action limits.
    pub ctbr: CtbrLimits,
    /// Reward weights.
    pub reward: RewardWeights,
    /// Domain randomisation.
    pub randomize: Randomize,
}

/// A count from any TOML integer, so that a negative one is refused with the key's range
/// (serde's own error says only `expected usize`). The range is checked later, in `validate`.
fn count<'de, D: serde::Deserializer<'de>>(d: D, bound: &b::Bound) -> Result<usize, D::Error> {
    let n = i64::deserialize(d)?;
    usize::try_from(n).map_err(|_| serde::de::Error::custom(format!("`{}` = {n}: {}", bound.key, bound.allowed())))
}

fn history_steps<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, &b::HISTORY_STEPS)
}

fn history_stride<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, &b::HISTORY_STRIDE)
}

impl Default for EnvSpec {
    fn default() -> Self {
        Self {
            action_mode: ActionMode::Residual,
            attitude: AttitudeRepr::RotationMatrix,
            horizons: vec![0.1, 0.3, 0.6],
            history_steps: 0,
            history_stride: 1,
            integral_tau: 0.0,
            residual: ResidualBounds::default(),
            ctbr: CtbrLimits::default(),
            reward: RewardWeights::default(),
            randomize: Randomize::default(),
        }
    }
}

impl Randomize {
    /// Whether nothing is drawn: no range given. (`trajectory_seed` alone draws nothing
    /// but a random path's seed, which `quadzen fly` keeps as written.)
    pub fn is_off(&self) -> bool {
        let Self { mass_scale, drag_scale, kh_scale, motor_time_constant, latency, wind_speed, speed_scale, .. } = self;
        [mass_scale, drag_scale, kh_scale, motor_time_constant, latency, wind_speed, speed_scale]
            .iter()
            .all(|r| r.is_none())
    }

    /// Checks every range against the bounds of what it draws (`scenario::bounds`).
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::RANDOMIZE_MASS_SCALE.check_range(self.mass_scale)?;
        b::RANDOMIZE_DRAG_SCALE.check_range(self.drag_scale)?;
        b::RANDOMIZE_KH_SCALE.check_range(self.kh_scale)?;
        b::RANDOMIZE_MOTOR_TIME_CONSTANT.check_range(self.motor_time_constant)?;
        b::RANDOMIZE_LATENCY.check_range(self.latency)?;
        b::RANDOMIZE_WIND_SPEED.check_range(self.wind_speed)?;
        b::RANDOMIZE_SPEED_SCALE.check_range(self.speed_scale)?;
        Ok(())
    }
}

impl EnvSpec {
    /// Checks every key of the section against its range (`scenario::bounds`). The number
    /// of horizons sets the observation's length, so it has a cap as well.
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::HORIZON_COUNT.check_len(self.horizons.len())?;
        b::HORIZON.check_each(&self.horizons)?;
        b::HISTORY_STEPS.check(self.history_steps as f64)?;
        b::HISTORY_STRIDE.check(self.history_stride as f64)?;
        b::INTEGRAL_TAU.check(self.integral_tau)?;
        b::RESIDUAL_COLLECTIVE.check(self.residual.collective)?;
        b::RESIDUAL_RATES.check_each(&self.residual.rates)?;
        b::CTBR_RATES.check_each(&self.ctbr.rates)?;
        let w = &self.reward;
        b::REWARD_POSITION.check(w.position)?;
        b::REWARD_VELOCITY.check(w.velocity)?;
        b::REWARD_EFFORT.check(w.effort)?;
        b::REWARD_SMOOTHNESS.check(w.smoothness)?;
        b::REWARD_CRASH.check(w.crash)?;
        self.randomize.validate()
    }
}
