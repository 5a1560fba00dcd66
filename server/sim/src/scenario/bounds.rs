//! The range of every numeric scenario key, the length of every string and list key, and the
//! caps on the products of keys that multiply one env's work or memory.
//!
//! A scenario may come from a network client the server does not trust, so nothing in it is
//! unbounded. The ranges are wide enough for any vehicle the model describes (a 10 g micro
//! quadrotor to a 100 kg lifter, a 50 Hz to a 20 kHz rate loop); they exclude only values no
//! flight needs, and every scenario in `scenarios/` sits well inside them.
//!
//! This table is the one source of the numbers: the `validate` functions beside each
//! section's type read it, and a test checks `docs/scenarios.md` against it.

use std::f64::consts::PI;

use super::error::{Invalid, number};

/// The interval one numeric key must lie in: `[min, max]`, or `(min, max]` when
/// `min_exclusive`. Non-finite values are never inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Dotted key as written in a scenario file; for an array key, the bound of each element.
    pub key: &'static str,
    /// What the value is, for the error message ("a rate").
    pub what: &'static str,
    /// SI unit, empty for a pure number.
    pub unit: &'static str,
    /// Lower end.
    pub min: f64,
    /// Whether `min` itself is excluded.
    pub min_exclusive: bool,
    /// Upper end, always included.
    pub max: f64,
}

impl Bound {
    const fn closed(key: &'static str, what: &'static str, unit: &'static str, min: f64, max: f64) -> Self {
        Self { key, what, unit, min, min_exclusive: false, max }
    }

    const fn above(key: &'static str, what: &'static str, unit: &'static str, min: f64, max: f64) -> Self {
        Self { key, what, unit, min, min_exclusive: true, max }
    }

    /// Whether `x` is finite and inside the interval.
    pub fn contains(&self, x: f64) -> bool {
        let above_min = if self.min_exclusive { x > self.min } else { x >= self.min };
        x.is_finite() && above_min && x <= self.max
    }

    /// The interval in words, as error messages give it: "a delay in s between 0 and 1",
    /// "a rate in Hz, > 0 and <= 20000".
    pub fn allowed(&self) -> String {
        let unit = if self.unit.is_empty() { String::new() } else { format!(" in {}", self.unit) };
        let (min, max) = (number(self.min), number(self.max));
        if self.min_exclusive {
            format!("{}{unit}, > {min} and <= {max}", self.what)
        } else {
            format!("{}{unit} between {min} and {max}", self.what)
        }
    }

    /// The interval in the notation of `docs/scenarios.md`: `[0, 1]` or `(0, 20000]`.
    pub fn interval(&self) -> String {
        let open = if self.min_exclusive { '(' } else { '[' };
        format!("{open}{}, {}]", number(self.min), number(self.max))
    }

    /// `x` if it is inside, else an error naming the key.
    pub(crate) fn check(&self, x: f64) -> Result<f64, Invalid> {
        self.check_as(self.key, x)
    }

    /// As `check`, naming `key` (an element such as `plant.wind.mean[1]`, or a key that shares
    /// this bound).
    pub(crate) fn check_as(&self, key: &str, x: f64) -> Result<f64, Invalid> {
        if self.contains(x) { Ok(x) } else { Err(Invalid::number(key, x, self.allowed())) }
    }

    /// `check` for every element of an array key, naming the element: `key[i]`.
    pub(crate) fn check_each(&self, xs: &[f64]) -> Result<(), Invalid> {
        for (i, x) in xs.iter().enumerate() {
            self.check_as(&format!("{}[{i}]", self.key), *x)?;
        }
        Ok(())
    }

    /// For a length bound: `n` (bytes or entries) inside, else an error giving the length,
    /// never the value itself (which may be megabytes).
    pub(crate) fn check_len(&self, n: usize) -> Result<(), Invalid> {
        let x = n as f64;
        if self.contains(x) {
            Ok(())
        } else {
            Err(Invalid::new(self.key, format!("({n} {})", self.unit), self.allowed()))
        }
    }

    /// For a randomisation range `[lo, hi]`: both ends inside and `lo <= hi`.
    pub(crate) fn check_range(&self, range: Option<[f64; 2]>) -> Result<(), Invalid> {
        match range {
            Some([lo, hi]) if !(self.contains(lo) && self.contains(hi) && lo <= hi) => {
                let unit = if self.unit.is_empty() { String::new() } else { format!(" ({})", self.unit) };
                Err(Invalid::new(
                    self.key,
                    format!("[{}, {}]", number(lo), number(hi)),
                    format!("a range [lo, hi]{unit} with {} <= lo <= hi <= {}", number(self.min), number(self.max)),
                ))
            }
            _ => Ok(()),
        }
    }
}

/// A cap on a quantity that several keys multiply together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limit {
    /// What is counted, as `docs/scenarios.md` names it.
    pub name: &'static str,
    /// The largest count accepted.
    pub max: u64,
}

/// One control step runs `round(plant.rate_loop.rate_hz / controller.rate_hz)` physics steps;
/// this caps it, so that one env step costs at most this many RK4 steps. It is what makes
/// `controller.rate_hz = 1e-300` an error. 1000 allows a 1 kHz rate loop under a 1 Hz
/// controller, or the paper's 4 kHz under 4 Hz.
pub const PHYSICS_STEPS_PER_CONTROL_STEP: Limit = Limit { name: "physics steps per control step", max: 1000 };

/// Control steps in one episode, `round((warmup + duration) * controller.rate_hz)`. Two
/// hours at 1 kHz fit; it bounds a whole flight's work (`quadzen fly`, an evaluation).
pub const CONTROL_STEPS_PER_EPISODE: Limit = Limit { name: "control steps per episode", max: 10_000_000 };

/// Commands waiting in the latency queue, `latency * controller.rate_hz`: one queue entry
/// per control step sent and not yet in effect, kept per env. 1 s at 1 kHz fits.
pub const COMMANDS_IN_FLIGHT: Limit = Limit { name: "commands in flight", max: 1000 };

/// Every cap across keys.
pub const LIMITS: &[Limit] = &[PHYSICS_STEPS_PER_CONTROL_STEP, CONTROL_STEPS_PER_EPISODE, COMMANDS_IN_FLIGHT];

// Lengths.
pub(crate) const NAME: Bound = Bound::closed("name", "a length", "bytes", 1.0, 64.0);
pub(crate) const DESCRIPTION: Bound = Bound::closed("description", "a length", "bytes", 0.0, 1024.0);
pub(crate) const HORIZON_COUNT: Bound =
    Bound::closed("env.horizons", "a number of look-ahead times", "entries", 0.0, 16.0);

/// The length of every string and list key.
pub const LENGTHS: &[Bound] = &[NAME, DESCRIPTION, HORIZON_COUNT];

// [episode]. A loop count turns into a time through the trajectory's period; the time it gives
// must also lie in the time's range.
pub(crate) const EPISODE_DURATION: Bound = Bound::above("episode.duration", "a time", "s", 0.0, 3600.0);
pub(crate) const EPISODE_LOOPS: Bound = Bound::above("episode.loops", "a number of loops", "", 0.0, 1000.0);
pub(crate) const EPISODE_WARMUP: Bound = Bound::closed("episode.warmup", "a time", "s", 0.0, 3600.0);
pub(crate) const EPISODE_WARMUP_LOOPS: Bound =
    Bound::closed("episode.warmup_loops", "a number of loops", "", 0.0, 1000.0);

// [vehicle]
pub(crate) const MASS: Bound = Bound::closed("vehicle.mass", "a mass", "kg", 0.01, 100.0);
pub(crate) const INERTIA: Bound = Bound::closed("vehicle.inertia", "a moment of inertia", "kg m^2", 1e-6, 100.0);
pub(crate) const ARM_X: Bound = Bound::closed("vehicle.arm_x", "a length", "m", 0.005, 10.0);
pub(crate) const ARM_Y: Bound = Bound::closed("vehicle.arm_y", "a length", "m", 0.005, 10.0);
pub(crate) const THRUST_TO_WEIGHT: Bound =
    Bound::above("vehicle.thrust_to_weight", "a thrust-to-weight ratio (the vehicle must hover)", "", 1.0, 30.0);
pub(crate) const ROTOR_THRUST_MIN: Bound = Bound::closed("vehicle.rotor_thrust_min", "a thrust", "N", 0.0, 1000.0);
pub(crate) const YAW_MOMENT_RATIO: Bound = Bound::above("vehicle.yaw_moment_ratio", "a length", "m", 0.0, 1.0);
pub(crate) const THRUST_COEFFICIENT: Bound =
    Bound::closed("vehicle.thrust_coefficient", "a thrust coefficient", "N/(rad/s)^2", 1e-10, 0.01);
pub(crate) const ROTOR_INERTIA: Bound =
    Bound::closed("vehicle.rotor_inertia", "a moment of inertia", "kg m^2", 0.0, 0.1);
pub(crate) const MOTOR_TIME_CONSTANT: Bound = Bound::closed("vehicle.motor_time_constant", "a time", "s", 0.0, 1.0);

// [plant]
pub(crate) const DRAG_DX: Bound = Bound::closed("plant.drag.dx", "a drag coefficient", "1/s", 0.0, 10.0);
pub(crate) const DRAG_DY: Bound = Bound::closed("plant.drag.dy", "a drag coefficient", "1/s", 0.0, 10.0);
pub(crate) const DRAG_DZ: Bound = Bound::closed("plant.drag.dz", "a drag coefficient", "1/s", 0.0, 10.0);
pub(crate) const KH: Bound = Bound::closed("plant.drag.kh", "a thrust coefficient", "1/m", 0.0, 1.0);
pub(crate) const TORQUE_DRAG_A: Bound = Bound::closed("plant.torque_drag_a", "a coefficient", "N s", 0.0, 10.0);
pub(crate) const TORQUE_DRAG_B: Bound = Bound::closed("plant.torque_drag_b", "a coefficient", "N m s", 0.0, 10.0);
pub(crate) const RATE_LOOP_HZ: Bound = Bound::closed("plant.rate_loop.rate_hz", "a rate", "Hz", 50.0, 20_000.0);
pub(crate) const RATE_LOOP_KP: Bound = Bound::closed("plant.rate_loop.kp", "a gain", "1/s", 0.0, 1000.0);
pub(crate) const RATE_LOOP_KD: Bound = Bound::closed("plant.rate_loop.kd", "a gain", "", 0.0, 10.0);
pub(crate) const LATENCY: Bound = Bound::closed("plant.latency", "a delay", "s", 0.0, 1.0);
pub(crate) const NOISE_POSITION: Bound = Bound::closed("plant.noise.position", "a standard deviation", "m", 0.0, 1.0);
pub(crate) const NOISE_VELOCITY: Bound =
    Bound::closed("plant.noise.velocity", "a standard deviation", "m/s", 0.0, 10.0);
pub(crate) const NOISE_ATTITUDE: Bound = Bound::closed("plant.noise.attitude", "a standard deviation", "rad", 0.0, 1.0);
pub(crate) const NOISE_RATE: Bound = Bound::closed("plant.noise.rate", "a standard deviation", "rad/s", 0.0, 10.0);
pub(crate) const ESTIMATE_RATE_HZ: Bound = Bound::closed("plant.estimate.rate_hz", "a rate", "Hz", 0.0, 20_000.0);
pub(crate) const ESTIMATE_DELAY: Bound = Bound::closed("plant.estimate.delay", "a delay", "s", 0.0, 1.0);
pub(crate) const THRUST_ERROR: Bound = Bound::closed("plant.thrust_error", "a relative error", "", -0.5, 0.5);
pub(crate) const THRUST_ERROR_RATE: Bound =
    Bound::closed("plant.thrust_error_rate", "a drift of the relative thrust error", "1/s", -0.01, 0.01);
pub(crate) const THRUST_ERROR_STD: Bound =
    Bound::closed("plant.thrust_error_std", "a standard deviation of the relative thrust error", "", 0.0, 0.2);
pub(crate) const THRUST_ERROR_TIME_CONSTANT: Bound =
    Bound::closed("plant.thrust_error_time_constant", "a time", "s", 0.0, 1000.0);
pub(crate) const DRAG_QUADRATIC: Bound =
    Bound::closed("plant.drag_quadratic", "a quadratic drag coefficient", "1/m", 0.0, 10.0);
pub(crate) const ROTOR_THRUST_SPREAD: Bound =
    Bound::closed("plant.rotor_thrust_spread", "a relative error", "", -0.5, 0.5);
pub(crate) const WIND_MEAN: Bound = Bound::closed("plant.wind.mean", "a velocity", "m/s", -50.0, 50.0);
pub(crate) const WIND_GUST_STD: Bound = Bound::closed("plant.wind.gust_std", "a standard deviation", "m/s", 0.0, 20.0);
pub(crate) const WIND_GUST_TIME_CONSTANT: Bound =
    Bound::closed("plant.wind.gust_time_constant", "a time", "s", 0.0, 1000.0);

// [controller]. Its drag may be negative so that any identification result reads back.
pub(crate) const CONTROL_RATE_HZ: Bound = Bound::above("controller.rate_hz", "a rate", "Hz", 0.0, 20_000.0);
pub(crate) const CONTROLLER_DX: Bound = Bound::closed("controller.drag.dx", "a drag coefficient", "1/s", -10.0, 10.0);
pub(crate) const CONTROLLER_DY: Bound = Bound::closed("controller.drag.dy", "a drag coefficient", "1/s", -10.0, 10.0);
pub(crate) const CONTROLLER_DZ: Bound = Bound::closed("controller.drag.dz", "a drag coefficient", "1/s", -10.0, 10.0);
pub(crate) const CONTROLLER_KH: Bound = Bound::closed("controller.drag.kh", "a thrust coefficient", "1/m", -1.0, 1.0);
pub(crate) const CONTROLLER_MASS: Bound = Bound::closed("controller.mass", "a mass", "kg", 0.01, 100.0);
pub(crate) const KP_XY: Bound = Bound::closed("controller.gains.kp_xy", "a gain", "1/s^2", 0.0, 1000.0);
pub(crate) const KD_XY: Bound = Bound::closed("controller.gains.kd_xy", "a gain", "1/s", 0.0, 100.0);
pub(crate) const KP_Z: Bound = Bound::closed("controller.gains.kp_z", "a gain", "1/s^2", 0.0, 1000.0);
pub(crate) const KD_Z: Bound = Bound::closed("controller.gains.kd_z", "a gain", "1/s", 0.0, 100.0);
pub(crate) const K_RP: Bound = Bound::closed("controller.gains.k_rp", "a gain", "1/s", 0.0, 1000.0);
pub(crate) const K_YAW: Bound = Bound::closed("controller.gains.k_yaw", "a gain", "1/s", 0.0, 1000.0);
pub(crate) const MAX_POS_ERR_XY: Bound =
    Bound::closed("controller.gains.max_pos_err_xy", "a distance", "m", 0.0, 100.0);
pub(crate) const MAX_POS_ERR_Z: Bound = Bound::closed("controller.gains.max_pos_err_z", "a distance", "m", 0.0, 100.0);
pub(crate) const MAX_VEL_ERR_XY: Bound = Bound::closed("controller.gains.max_vel_err_xy", "a speed", "m/s", 0.0, 100.0);
pub(crate) const MAX_VEL_ERR_Z: Bound = Bound::closed("controller.gains.max_vel_err_z", "a speed", "m/s", 0.0, 100.0);
pub(crate) const LATENCY_COMPENSATION: Bound =
    Bound::closed("controller.latency_compensation", "a delay", "s", 0.0, 1.0);
pub(crate) const MIN_COLLECTIVE: Bound =
    Bound::closed("controller.gains.min_collective", "an acceleration", "m/s^2", 0.0, 100.0);
pub(crate) const KI_XY: Bound = Bound::closed("controller.gains.ki_xy", "a gain", "1/s^3", 0.0, 1000.0);
pub(crate) const KI_Z: Bound = Bound::closed("controller.gains.ki_z", "a gain", "1/s^3", 0.0, 1000.0);
pub(crate) const INTEGRAL_LIMIT_XY: Bound =
    Bound::closed("controller.gains.integral_limit_xy", "an acceleration", "m/s^2", 0.0, 100.0);
pub(crate) const INTEGRAL_LIMIT_Z: Bound =
    Bound::closed("controller.gains.integral_limit_z", "an acceleration", "m/s^2", 0.0, 100.0);

// [trajectory]. `center` and `speed` are shared by the kinds that have them.
pub(crate) const POSITION: Bound = Bound::closed("trajectory.position", "a coordinate", "m", -10_000.0, 10_000.0);
pub(crate) const CENTER: Bound = Bound::closed("trajectory.center", "a coordinate", "m", -10_000.0, 10_000.0);
pub(crate) const RADIUS: Bound = Bound::above("trajectory.radius", "a radius", "m", 0.0, 1000.0);
pub(crate) const SPEED: Bound = Bound::above("trajectory.speed", "a speed", "m/s", 0.0, 100.0);
pub(crate) const PHASE: Bound = Bound::closed("trajectory.phase", "an angle", "rad", -1000.0, 1000.0);
pub(crate) const TILT: Bound = Bound::closed("trajectory.tilt", "an angle", "rad", -1000.0, 1000.0);
pub(crate) const TILT_AXIS: Bound = Bound::closed("trajectory.tilt_axis", "an angle", "rad", -1000.0, 1000.0);
pub(crate) const RAMP_MAX_SPEED: Bound = Bound::above("trajectory.ramp.max_speed", "a speed", "m/s", 0.0, 100.0);
pub(crate) const RAMP_DURATION: Bound = Bound::above("trajectory.ramp.duration", "a time", "s", 0.0, 3600.0);
pub(crate) const SIZE: Bound = Bound::above("trajectory.size", "a half-width", "m", 0.0, 1000.0);
pub(crate) const EXTENT: Bound = Bound::closed("trajectory.extent", "a half-width", "m", 0.0, 1000.0);
pub(crate) const TERMS: Bound = Bound::closed(
    "trajectory.terms",
    "a number of sinusoids per axis",
    "",
    1.0,
    crate::trajectory::MAX_RANDOM_TERMS as f64,
);
pub(crate) const MIN_PERIOD: Bound = Bound::above("trajectory.min_period", "a period", "s", 0.0, 3600.0);
pub(crate) const MAX_PERIOD: Bound = Bound::above("trajectory.max_period", "a period", "s", 0.0, 3600.0);
pub(crate) const V_MAX: Bound = Bound::above("trajectory.v_max", "a speed", "m/s", 0.0, 100.0);
pub(crate) const A_MAX: Bound = Bound::above("trajectory.a_max", "an acceleration", "m/s^2", 0.0, 1000.0);

// [heading]
pub(crate) const PSI: Bound = Bound::closed("heading.psi", "an angle", "rad", -1000.0, 1000.0);
pub(crate) const PSI0: Bound = Bound::closed("heading.psi0", "an angle", "rad", -1000.0, 1000.0);
pub(crate) const HEADING_RATE: Bound = Bound::closed("heading.rate", "a rate", "rad/s", -100.0, 100.0);

// [initial]: an attitude offset up to a half turn either way, rates as the heading's.
pub(crate) const INITIAL_POSITION: Bound = Bound::closed("initial.position", "an offset", "m", -100.0, 100.0);
pub(crate) const INITIAL_VELOCITY: Bound = Bound::closed("initial.velocity", "a velocity", "m/s", -50.0, 50.0);
pub(crate) const INITIAL_ATTITUDE: Bound = Bound::closed("initial.attitude", "an angle", "rad", -PI, PI);
pub(crate) const INITIAL_RATES: Bound = Bound::closed("initial.rates", "a rate", "rad/s", -100.0, 100.0);
pub(crate) const INITIAL_POSITION_SPREAD: Bound =
    Bound::closed("initial.position_spread", "a half-width", "m", 0.0, 100.0);
pub(crate) const INITIAL_VELOCITY_SPREAD: Bound =
    Bound::closed("initial.velocity_spread", "a half-width", "m/s", 0.0, 50.0);
pub(crate) const INITIAL_ATTITUDE_SPREAD: Bound =
    Bound::closed("initial.attitude_spread", "a half-width", "rad", 0.0, PI);
pub(crate) const INITIAL_RATES_SPREAD: Bound =
    Bound::closed("initial.rates_spread", "a half-width", "rad/s", 0.0, 100.0);

// [crash]
pub(crate) const GROUND_Z: Bound = Bound::closed("crash.ground_z", "a height", "m", -10_000.0, 10_000.0);
pub(crate) const BOX_MIN: Bound = Bound::closed("crash.box_min", "a coordinate", "m", -10_000.0, 10_000.0);
pub(crate) const BOX_MAX: Bound = Bound::closed("crash.box_max", "a coordinate", "m", -10_000.0, 10_000.0);
pub(crate) const MAX_POSITION_ERROR: Bound = Bound::above("crash.max_position_error", "a distance", "m", 0.0, 10_000.0);

// [env]
pub(crate) const HORIZON: Bound = Bound::closed("env.horizons", "a look-ahead time", "s", 0.0, 10.0);
// Each history entry adds ten values to the observation and one snapshot per stride step to
// the env's memory, so both have caps; 55 control steps are one second at the default rate.
pub(crate) const HISTORY_STEPS: Bound = Bound::closed("env.history_steps", "a number of entries", "", 0.0, 32.0);
pub(crate) const HISTORY_STRIDE: Bound =
    Bound::closed("env.history_stride", "a number of control steps", "", 1.0, 55.0);
pub(crate) const INTEGRAL_TAU: Bound = Bound::closed("env.integral_tau", "a time constant", "s", 0.0, 100.0);
pub(crate) const RESIDUAL_COLLECTIVE: Bound = Bound::closed("env.residual.collective", "a bound", "m/s^2", 0.0, 100.0);
pub(crate) const RESIDUAL_RATES: Bound = Bound::closed("env.residual.rates", "a bound", "rad/s", 0.0, 100.0);
pub(crate) const CTBR_RATES: Bound = Bound::above("env.ctbr.rates", "a limit", "rad/s", 0.0, 100.0);
pub(crate) const REWARD_POSITION: Bound = Bound::closed("env.reward.position", "a weight", "1/m", 0.0, 1e6);
pub(crate) const REWARD_VELOCITY: Bound = Bound::closed("env.reward.velocity", "a weight", "s/m", 0.0, 1e6);
pub(crate) const REWARD_EFFORT: Bound = Bound::closed("env.reward.effort", "a weight", "", 0.0, 1e6);
pub(crate) const REWARD_SMOOTHNESS: Bound = Bound::closed("env.reward.smoothness", "a weight", "", 0.0, 1e6);
pub(crate) const REWARD_CRASH: Bound = Bound::closed("env.reward.crash", "a penalty", "", 0.0, 1e6);
pub(crate) const RANDOMIZE_MASS_SCALE: Bound = Bound::closed("env.randomize.mass_scale", "a scale", "", 0.1, 10.0);
pub(crate) const RANDOMIZE_DRAG_SCALE: Bound = Bound::closed("env.randomize.drag_scale", "a scale", "", 0.0, 10.0);
pub(crate) const RANDOMIZE_KH_SCALE: Bound = Bound::closed("env.randomize.kh_scale", "a scale", "", 0.0, 10.0);
pub(crate) const RANDOMIZE_MOTOR_TIME_CONSTANT: Bound =
    Bound::closed("env.randomize.motor_time_constant", "a time", "s", 0.0, 1.0);
pub(crate) const RANDOMIZE_LATENCY: Bound = Bound::closed("env.randomize.latency", "a delay", "s", 0.0, 1.0);
pub(crate) const RANDOMIZE_WIND_SPEED: Bound = Bound::closed("env.randomize.wind_speed", "a speed", "m/s", 0.0, 30.0);
pub(crate) const RANDOMIZE_SPEED_SCALE: Bound = Bound::closed("env.randomize.speed_scale", "a scale", "", 0.01, 10.0);

/// The range of every numeric key, in the order of `docs/scenarios.md`.
pub const BOUNDS: &[Bound] = &[
    EPISODE_DURATION,
    EPISODE_LOOPS,
    EPISODE_WARMUP,
    EPISODE_WARMUP_LOOPS,
    MASS,
    INERTIA,
    ARM_X,
    ARM_Y,
    THRUST_TO_WEIGHT,
    ROTOR_THRUST_MIN,
    YAW_MOMENT_RATIO,
    THRUST_COEFFICIENT,
    ROTOR_INERTIA,
    MOTOR_TIME_CONSTANT,
    DRAG_DX,
    DRAG_DY,
    DRAG_DZ,
    KH,
    TORQUE_DRAG_A,
    TORQUE_DRAG_B,
    RATE_LOOP_HZ,
    RATE_LOOP_KP,
    RATE_LOOP_KD,
    LATENCY,
    NOISE_POSITION,
    NOISE_VELOCITY,
    NOISE_ATTITUDE,
    NOISE_RATE,
    ESTIMATE_RATE_HZ,
    ESTIMATE_DELAY,
    THRUST_ERROR,
    THRUST_ERROR_RATE,
    THRUST_ERROR_STD,
    THRUST_ERROR_TIME_CONSTANT,
    ROTOR_THRUST_SPREAD,
    DRAG_QUADRATIC,
    WIND_MEAN,
    WIND_GUST_STD,
    WIND_GUST_TIME_CONSTANT,
    CONTROL_RATE_HZ,
    CONTROLLER_DX,
    CONTROLLER_DY,
    CONTROLLER_DZ,
    CONTROLLER_KH,
    CONTROLLER_MASS,
    LATENCY_COMPENSATION,
    KP_XY,
    KD_XY,
    KP_Z,
    KD_Z,
    K_RP,
    K_YAW,
    MAX_POS_ERR_XY,
    MAX_POS_ERR_Z,
    MAX_VEL_ERR_XY,
    MAX_VEL_ERR_Z,
    MIN_COLLECTIVE,
    KI_XY,
    KI_Z,
    INTEGRAL_LIMIT_XY,
    INTEGRAL_LIMIT_Z,
    POSITION,
    CENTER,
    RADIUS,
    SPEED,
    PHASE,
    TILT,
    TILT_AXIS,
    RAMP_MAX_SPEED,
    RAMP_DURATION,
    SIZE,
    EXTENT,
    TERMS,
    MIN_PERIOD,
    MAX_PERIOD,
    V_MAX,
    A_MAX,
    PSI,
    PSI0,
    HEADING_RATE,
    INITIAL_POSITION,
    INITIAL_VELOCITY,
    INITIAL_ATTITUDE,
    INITIAL_RATES,
    INITIAL_POSITION_SPREAD,
    INITIAL_VELOCITY_SPREAD,
    INITIAL_ATTITUDE_SPREAD,
    INITIAL_RATES_SPREAD,
    GROUND_Z,
    BOX_MIN,
    BOX_MAX,
    MAX_POSITION_ERROR,
    HORIZON,
    HISTORY_STEPS,
    HISTORY_STRIDE,
    INTEGRAL_TAU,
    RESIDUAL_COLLECTIVE,
    RESIDUAL_RATES,
    CTBR_RATES,
    REWARD_POSITION,
    REWARD_VELOCITY,
    REWARD_EFFORT,
    REWARD_SMOOTHNESS,
    REWARD_CRASH,
    RANDOMIZE_MASS_SCALE,
    RANDOMIZE_DRAG_SCALE,
    RANDOMIZE_KH_SCALE,
    RANDOMIZE_MOTOR_TIME_CONSTANT,
    RANDOMIZE_LATENCY,
    RANDOMIZE_WIND_SPEED,
    RANDOMIZE_SPEED_SCALE,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unique_and_intervals_are_finite_and_not_empty() {
        for (i, b) in BOUNDS.iter().enumerate() {
            assert!(b.min.is_finite() && b.max.is_finite() && b.min < b.max, "{b:?}");
            assert!(BOUNDS[..i].iter().all(|a| a.key != b.key), "{} twice", b.key);
        }
        for b in LENGTHS {
            assert!(b.min >= 0.0 && b.max.fract() == 0.0 && b.min < b.max, "{b:?}");
        }
    }

    #[test]
    fn ends_are_inside_and_their_neighbours_outside() {
        for b in BOUNDS {
            assert!(b.contains(b.max) && !b.contains(b.max.next_up()), "{}", b.key);
            assert_eq!(b.contains(b.min), !b.min_exclusive, "{}", b.key);
            assert!(!b.contains(b.min.next_down()) && b.contains(b.min.next_up()), "{}", b.key);
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert!(!b.contains(x), "{} {x}", b.key);
            }
        }
    }

    #[test]
    fn messages_read_as_the_existing_ones() {
        assert_eq!(LATENCY.allowed(), "a delay in s between 0 and 1");
        assert_eq!(CONTROL_RATE_HZ.allowed(), "a rate in Hz, > 0 and <= 20000");
        assert_eq!(CONTROL_RATE_HZ.interval(), "(0, 20000]");
        assert_eq!(EPISODE_LOOPS.allowed(), "a number of loops, > 0 and <= 1000");
    }
}
