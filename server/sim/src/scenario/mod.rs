//! Scenarios: a TOML file that describes a run completely (vehicle, plant effects, controller,
//! trajectory, rates, duration, seed). Parsing is strict: an unknown key or a bad value is an
//! error naming the source, the key and what is allowed.

mod error;
mod schema;

pub use error::ScenarioError;
pub use schema::{ControllerSpec, ControllerVariant, PlantPreset, PlantSpec, RunSpec, ScenarioFile};

use error::{Invalid, check, check_all};

use crate::control::{ControllerParams, DragCoefficients};
use crate::crash::CrashLimits;
use crate::env::EnvSpec;
use crate::flight::Flight;
use crate::plant::{Actuation, PlantParams};
use crate::trajectory::{HeadingSpec, PathSpec, Reference};

/// A validated scenario, ready to fly.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What it is for.
    pub description: String,
    /// Seeds noise, wind and random trajectories.
    pub seed: u64,
    /// The plant, with the vehicle inside.
    pub plant: PlantParams,
    /// Controller variant as written (for reports).
    pub variant: ControllerVariant,
    /// The controller's drag model and gains (drag zero for `no-drag`).
    pub controller: ControllerParams,
    /// Control rate, Hz.
    pub control_hz: f64,
    /// The path as written, kept so that randomised copies can be built per seed.
    pub path: PathSpec,
    /// The heading as written.
    pub heading: HeadingSpec,
    /// The built reference.
    pub reference: Reference,
    /// Warm-up before the metrics start, s.
    pub warmup: f64,
    /// Measured flight time after the warm-up, s.
    pub duration: f64,
    /// Crash limits.
    pub crash: CrashLimits,
    /// The RL environment's settings.
    pub env: EnvSpec,
    /// The decoded file, for echoing the configuration.
    pub file: ScenarioFile,
}

impl Scenario {
    /// Parses and validates scenario text. `source_name` (a path or a built-in name) appears
    /// in every error.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let file = parse(text, source_name)?;
        Self::from_file(file, source_name)
    }

    /// Validates an already decoded file.
    pub fn from_file(file: ScenarioFile, source_name: &str) -> Result<Self, ScenarioError> {
        resolve(file).map_err(|e| ScenarioError::Invalid {
            source_name: source_name.to_string(),
            key: e.key,
            value: e.value,
            allowed: e.allowed,
        })
    }

    /// Switches the controller variant, keeping the scenario's gains. `drag` replaces the
    /// coefficients of the drag-aware variant.
    pub fn set_controller(&mut self, variant: ControllerVariant, drag: Option<DragCoefficients>) {
        self.variant = variant;
        if let Some(d) = drag {
            self.file.controller.drag = d;
        }
        self.controller.drag = match variant {
            ControllerVariant::NoDrag => DragCoefficients::NONE,
            ControllerVariant::DragAware => self.file.controller.drag,
        };
    }

    /// A flight of this scenario, reset with its seed.
    pub fn flight(&self) -> Flight {
        let mut f =
            Flight::new(self.plant.clone(), self.controller, self.reference.clone(), self.control_hz, self.crash);
        f.reset(self.seed);
        f
    }

    /// Number of control steps in warm-up plus duration.
    pub fn total_steps(&self) -> usize {
        ((self.warmup + self.duration) * self.control_hz).round() as usize
    }

    /// Number of warm-up control steps.
    pub fn warmup_steps(&self) -> usize {
        (self.warmup * self.control_hz).round() as usize
    }
}

fn parse(text: &str, source_name: &str) -> Result<ScenarioFile, ScenarioError> {
    let parse_error = |key: String, e: &toml::de::Error| {
        let line = e.span().map(|s| format!(" (line {})", 1 + text[..s.start.min(text.len())].matches('\n').count()));
        ScenarioError::Parse {
            source_name: source_name.to_string(),
            key,
            line: line.unwrap_or_default(),
            message: e.message().trim().to_string(),
        }
    };
    let de = toml::Deserializer::parse(text).map_err(|e| parse_error(".".into(), &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| parse_error(e.path().to_string(), e.inner()))
}

fn resolve(file: ScenarioFile) -> Result<Scenario, Invalid> {
    let plant = resolve_plant(&file)?;
    let c = &file.controller;
    check(
        "controller.rate_hz",
        c.rate_hz,
        |x| x > 0.0 && x <= plant.rate_loop.rate_hz,
        "a rate in Hz, > 0 and <= plant.rate_loop.rate_hz",
    )?;
    if !c.drag.is_finite() {
        return Err(Invalid::new("controller.drag", format!("{:?}", c.drag), "finite numbers"));
    }
    let g = &c.gains;
    for (k, x) in [
        ("kp_xy", g.kp_xy),
        ("kd_xy", g.kd_xy),
        ("kp_z", g.kp_z),
        ("kd_z", g.kd_z),
        ("k_rp", g.k_rp),
        ("k_yaw", g.k_yaw),
        ("max_pos_err_xy", g.max_pos_err_xy),
        ("max_pos_err_z", g.max_pos_err_z),
        ("max_vel_err_xy", g.max_vel_err_xy),
        ("max_vel_err_z", g.max_vel_err_z),
        ("min_collective", g.min_collective),
    ] {
        check(&format!("controller.gains.{k}"), x, |x| x >= 0.0, "a finite number >= 0")?;
    }
    let drag = match c.variant {
        ControllerVariant::NoDrag => DragCoefficients::NONE,
        ControllerVariant::DragAware => c.drag,
    };
    let controller = ControllerParams { drag, gains: c.gains, rate_feedforward_midpoint: c.rate_feedforward_midpoint };

    let reference =
        file.trajectory.build(&file.heading).map_err(|e| Invalid::new("trajectory", "(see message)", e.to_string()))?;

    let (warmup, duration) = resolve_run(&file.run, reference.period())?;
    validate_env(&file.env)?;
    let cr = &file.crash;
    check("crash.max_position_error", cr.max_position_error, |x| x > 0.0, "a distance in m, > 0")?;
    check("crash.ground_z", cr.ground_z, |_| true, "a finite height in m")?;
    for i in 0..3 {
        if cr.box_min[i].partial_cmp(&cr.box_max[i]) != Some(std::cmp::Ordering::Less) {
            return Err(Invalid::new(format!("crash.box_min[{i}]"), cr.box_min[i], "finite and below crash.box_max"));
        }
    }
    Ok(Scenario {
        name: file.name.clone(),
        description: file.description.clone(),
        seed: file.seed,
        plant,
        variant: c.variant,
        controller,
        control_hz: c.rate_hz,
        path: file.trajectory.clone(),
        heading: file.heading.clone(),
        reference,
        warmup,
        duration,
        crash: *cr,
        env: file.env.clone(),
        file,
    })
}

fn resolve_run(run: &RunSpec, period: Option<f64>) -> Result<(f64, f64), Invalid> {
    let need_period = |key: &str| {
        period.ok_or_else(|| {
            Invalid::new(
                key,
                "loops",
                "only for periodic trajectories (constant-speed circle or lemniscate); use a time in s",
            )
        })
    };
    let duration = match (run.duration, run.loops) {
        (Some(d), None) => {
            check("run.duration", d, |x| x > 0.0, "a time in s, > 0")?;
            d
        }
        (None, Some(n)) => {
            check("run.loops", n, |x| x > 0.0, "a number of loops, > 0")?;
            n * need_period("run.loops")?
        }
        (None, None) => {
            return Err(Invalid::new("run", "neither", "give run.duration (s) or run.loops"));
        }
        (Some(_), Some(_)) => {
            return Err(Invalid::new("run", "both duration and loops", "give only one of run.duration and run.loops"));
        }
    };
    let warmup = match (run.warmup, run.warmup_loops) {
        (None, None) => 0.0,
        (Some(w), None) => {
            check("run.warmup", w, |x| x >= 0.0, "a time in s, >= 0")?;
            w
        }
        (None, Some(n)) => {
            check("run.warmup_loops", n, |x| x >= 0.0, "a number of loops, >= 0")?;
            n * need_period("run.warmup_loops")?
        }
        (Some(_), Some(_)) => {
            return Err(Invalid::new(
                "run",
                "both warmup and warmup_loops",
                "give only one of run.warmup and run.warmup_loops",
            ));
        }
    };
    Ok((warmup, duration))
}

fn resolve_plant(file: &ScenarioFile) -> Result<PlantParams, Invalid> {
    let s = &file.plant;
    let mut p = match s.preset {
        PlantPreset::Ideal => PlantParams::ideal(),
        PlantPreset::Realistic => PlantParams::realistic(),
    };
    p.vehicle = file.vehicle.clone();
    if let Some(x) = s.drag {
        p.drag = x;
    }
    if let Some(x) = s.kh {
        p.kh = x;
    }
    if let Some(x) = s.drag_model {
        p.drag_model = x;
    }
    if let Some(x) = s.torque_drag_a {
        p.torque_drag_a = x;
    }
    if let Some(x) = s.torque_drag_b {
        p.torque_drag_b = x;
    }
    if let Some(x) = s.actuation {
        p.actuation = x;
    }
    if let Some(x) = s.motor_lag {
        p.motor_lag = x;
    }
    if let Some(x) = s.gyroscopic {
        p.gyroscopic = x;
    }
    if let Some(x) = s.rate_loop {
        p.rate_loop = x;
    }
    if let Some(x) = s.latency {
        p.latency = x;
    }
    if let Some(x) = s.noise {
        p.noise = x;
    }
    if let Some(x) = s.wind {
        p.wind = x;
    }
    validate_plant(&p)?;
    Ok(p)
}

fn validate_plant(p: &PlantParams) -> Result<(), Invalid> {
    let v = &p.vehicle;
    check("vehicle.mass", v.mass, |x| x > 0.0, "a mass in kg, > 0")?;
    check_all("vehicle.inertia", &v.inertia, |x| x > 0.0, "moments of inertia in kg m^2, > 0")?;
    check("vehicle.arm_x", v.arm_x, |x| x > 0.0, "a length in m, > 0")?;
    check("vehicle.arm_y", v.arm_y, |x| x > 0.0, "a length in m, > 0")?;
    check(
        "vehicle.thrust_to_weight",
        v.thrust_to_weight,
        |x| x > 1.0,
        "a ratio > 1 (the vehicle must be able to hover)",
    )?;
    check(
        "vehicle.rotor_thrust_min",
        v.rotor_thrust_min,
        |x| x >= 0.0 && x < v.rotor_thrust_max(),
        "a thrust in N, >= 0 and below the rotor maximum",
    )?;
    check("vehicle.yaw_moment_ratio", v.yaw_moment_ratio, |x| x > 0.0, "a length in m, > 0")?;
    check("vehicle.thrust_coefficient", v.thrust_coefficient, |x| x > 0.0, "N/(rad/s)^2, > 0")?;
    check("vehicle.rotor_inertia", v.rotor_inertia, |x| x >= 0.0, "kg m^2, >= 0")?;
    check("vehicle.motor_time_constant", v.motor_time_constant, |x| x >= 0.0, "a time in s, >= 0")?;
    check_all("plant.drag", &p.drag, |x| x >= 0.0, "coefficients in 1/s, >= 0")?;
    check("plant.kh", p.kh, |x| x >= 0.0, "1/m, >= 0")?;
    check_all("plant.torque_drag_a", &p.torque_drag_a, |x| x >= 0.0, ">= 0")?;
    check_all("plant.torque_drag_b", &p.torque_drag_b, |x| x >= 0.0, ">= 0")?;
    check(
        "plant.rate_loop.rate_hz",
        p.rate_loop.rate_hz,
        |x| (50.0..=20_000.0).contains(&x),
        "a rate in Hz between 50 and 20000 (1000 default, 4000 as on the paper's flight controller)",
    )?;
    check_all("plant.rate_loop.kp", &p.rate_loop.kp, |x| x >= 0.0, "gains in 1/s, >= 0")?;
    check_all("plant.rate_loop.kd", &p.rate_loop.kd, |x| x >= 0.0, "gains, >= 0")?;
    check("plant.latency", p.latency, |x| (0.0..=1.0).contains(&x), "a delay in s between 0 and 1")?;
    let n = &p.noise;
    check_all(
        "plant.noise",
        &[n.position, n.velocity, n.attitude, n.rate],
        |x| x >= 0.0,
        "standard deviations, >= 0 (position, velocity, attitude, rate)",
    )?;
    check_all("plant.wind.mean", &p.wind.mean, |_| true, "finite velocities in m/s")?;
    check_all("plant.wind.gust_std", &p.wind.gust_std, |x| x >= 0.0, "standard deviations in m/s, >= 0")?;
    check("plant.wind.gust_time_constant", p.wind.gust_time_constant, |x| x >= 0.0, "a time in s, >= 0")?;
    if p.actuation == Actuation::Ideal && (p.motor_lag || p.gyroscopic) {
        return Err(Invalid::new(
            "plant.actuation",
            "ideal",
            "`rotors` when plant.motor_lag or plant.gyroscopic is true",
        ));
    }
    Ok(())
}

fn validate_env(e: &EnvSpec) -> Result<(), Invalid> {
    if e.horizons.len() > 16 {
        return Err(Invalid::new(
            "env.horizons",
            format!("{} entries", e.horizons.len()),
            "at most 16 look-ahead times",
        ));
    }
    check_all("env.horizons", &e.horizons, |x| (0.0..=10.0).contains(&x), "look-ahead times in s between 0 and 10")?;
    check("env.residual.collective", e.residual.collective, |x| x >= 0.0, "a bound in m/s^2, >= 0")?;
    check_all("env.residual.rates", &e.residual.rates, |x| x >= 0.0, "bounds in rad/s, >= 0")?;
    check_all("env.ctbr.rates", &e.ctbr.rates, |x| x > 0.0, "limits in rad/s, > 0")?;
    let w = &e.reward;
    check_all(
        "env.reward",
        &[w.position, w.velocity, w.effort, w.smoothness, w.crash],
        |x| x >= 0.0,
        "weights >= 0 (position, velocity, effort, smoothness, crash)",
    )?;
    let r = &e.randomize;
    let ranges: [(&str, Option<[f64; 2]>, f64, f64); 7] = [
        ("mass_scale", r.mass_scale, 0.1, 10.0),
        ("drag_scale", r.drag_scale, 0.0, 10.0),
        ("kh_scale", r.kh_scale, 0.0, 10.0),
        ("motor_time_constant", r.motor_time_constant, 0.0, 1.0),
        ("latency", r.latency, 0.0, 1.0),
        ("wind_speed", r.wind_speed, 0.0, 30.0),
        ("speed_scale", r.speed_scale, 0.01, 10.0),
    ];
    for (name, range, min, max) in ranges {
        if let Some([lo, hi]) = range {
            let ok = lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max;
            if !ok {
                return Err(Invalid::new(
                    format!("env.randomize.{name}"),
                    format!("[{lo}, {hi}]"),
                    format!("a range [lo, hi] with {min} <= lo <= hi <= {max}"),
                ));
            }
        }
    }
    Ok(())
}
