//! What a scenario can fly, across sections: the checks that refuse a scenario no flight of it
//! can survive, and the warnings for one that is legal but will not fly as asked.
//!
//! Refused (at parse time, like every other invalid value): a reference that leaves the flight
//! volume (`[crash]`'s ground and box), because tracking it means crashing there; and a start
//! outside that volume, which has crashed before its first step. Both are geometry, true for
//! every controller.
//!
//! Warned (the scenario is legal, and a study may want it): a controller whose believed mass
//! cannot hold the vehicle's height, a reference that asks for more thrust than the rotors have,
//! a latency compensation longer than every delay of the scenario, and a random trajectory
//! whose envelope leaves the volume. `docs/scenarios.md#what-cannot-fly` gives the rules and why.

use serde::Serialize;

use super::error::{Invalid, number, rounded};
use super::{Randomize, Scenario};
use crate::crash::CrashLimits;
use crate::frames::{GRAVITY, Vec3, z_world};
use crate::initial::InitialOffset;
use crate::plant::Actuation;
use crate::trajectory::{PathSpec, Reference};

/// Reference samples a check takes evenly over the whole flight, and as many again over one
/// loop of a periodic path. A sample is a point of the reference, so a violation found is
/// real; one between samples is missed by at most a loop's arc over 2048 samples.
const SAMPLES: usize = 2048;

/// Something legal in a scenario that will not fly as asked: the key, its value and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioWarning {
    /// The dotted key that causes it.
    pub key: String,
    /// Its value, as written in messages.
    pub value: String,
    /// What will happen, with the numbers that show it.
    pub message: String,
}

impl std::fmt::Display for ScenarioWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` = {}: {}", self.key, self.value, self.message)
    }
}

impl ScenarioWarning {
    fn new(key: impl Into<String>, value: impl Into<String>, message: String) -> Self {
        Self { key: key.into(), value: value.into(), message }
    }
}

/// The times the reference is sampled at over a flight of `flight_time` s.
fn sample_times(period: Option<f64>, flight_time: f64) -> impl Iterator<Item = f64> {
    let even = (0..=SAMPLES).map(move |k| flight_time * k as f64 / SAMPLES as f64);
    let looped = period
        .filter(|p| *p < flight_time)
        .into_iter()
        .flat_map(|p| (0..SAMPLES).map(move |k| p * k as f64 / SAMPLES as f64));
    even.chain(looped)
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// How far `p` is outside the volume `CrashLimits::check` allows (m, > 0 outside), and which
/// side it crosses, in words.
fn outside(p: &Vec3, crash: &CrashLimits) -> Option<(f64, String)> {
    let mut worst: Option<(f64, String)> = None;
    let mut consider = |excess: f64, why: &dyn Fn() -> String| {
        if excess > 0.0 && worst.as_ref().is_none_or(|(w, _)| excess > *w) {
            worst = Some((excess, why()));
        }
    };
    consider(crash.ground_z - p.z, &|| {
        format!("z = {} m, below crash.ground_z = {} m", rounded(p.z), number(crash.ground_z))
    });
    for i in 0..3 {
        consider(crash.box_min[i] - p[i], &|| {
            format!("{} = {} m, below crash.box_min[{i}] = {} m", AXES[i], rounded(p[i]), number(crash.box_min[i]))
        });
        consider(p[i] - crash.box_max[i], &|| {
            format!("{} = {} m, above crash.box_max[{i}] = {} m", AXES[i], rounded(p[i]), number(crash.box_max[i]))
        });
    }
    worst
}

fn vector(x: [f64; 3]) -> String {
    format!("[{}, {}, {}]", number(x[0]), number(x[1]), number(x[2]))
}

/// The key that places `path`, and its value.
fn placement(path: &PathSpec) -> (&'static str, [f64; 3]) {
    match path {
        PathSpec::Hover(h) => ("trajectory.position", h.position),
        PathSpec::Circle(c) => ("trajectory.center", c.center),
        PathSpec::Lemniscate(l) => ("trajectory.center", l.center),
        PathSpec::Random(r) => ("trajectory.center", r.center),
    }
}

/// Refuses a reference that leaves the flight volume within `flight_time` s: the controller
/// tracks it, so a flight crashes where it does.
pub(super) fn check_reference_in_volume(
    path: &PathSpec,
    reference: &Reference,
    flight_time: f64,
    crash: &CrashLimits,
) -> Result<(), Invalid> {
    let farthest = sample_times(reference.period(), flight_time)
        .filter_map(|t| outside(&reference.position(t), crash).map(|(excess, why)| (excess, why, t)))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let Some((_, why, t)) = farthest else {
        return Ok(());
    };
    let (key, at) = placement(path);
    Err(Invalid::new(
        key,
        vector(at),
        format!(
            "a reference inside the flight volume of [crash]: it reaches {why} at t = {} s, where a flight that \
             tracks it crashes; move the trajectory or the crash limits",
            rounded(t)
        ),
    ))
}

/// Refuses a start outside the flight volume (the reference's start plus the `[initial]`
/// offset, at its farthest draw per axis): such a flight has crashed before its first step.
pub(super) fn check_start_in_volume(
    initial: &InitialOffset,
    reference: &Reference,
    crash: &CrashLimits,
) -> Result<(), Invalid> {
    let p0 = reference.position(0.0);
    for i in 0..3 {
        let (offset, spread) = (initial.position[i], initial.position_spread[i]);
        let low = if i == 2 { crash.box_min[2].max(crash.ground_z) } else { crash.box_min[i] };
        let (floor, floor_name) = if i == 2 && crash.ground_z >= crash.box_min[2] {
            (low, "crash.ground_z".to_string())
        } else {
            (low, format!("crash.box_min[{i}]"))
        };
        let ceiling = crash.box_max[i];
        let (lo, hi) = (p0[i] + offset - spread, p0[i] + offset + spread);
        let beyond = if lo < floor {
            Some((lo, "lowest", "-", "below", floor_name, floor, p0[i] + offset < floor))
        } else if hi > ceiling {
            Some((hi, "highest", "+", "above", format!("crash.box_max[{i}]"), ceiling, p0[i] + offset > ceiling))
        } else {
            None
        };
        if let Some((at, end, sign, side, limit_name, limit, by_offset)) = beyond {
            let (key, value) = if by_offset || spread == 0.0 {
                (format!("initial.position[{i}]"), offset)
            } else {
                (format!("initial.position_spread[{i}]"), spread)
            };
            return Err(Invalid::number(
                key,
                value,
                format!(
                    "a start inside the flight volume: the reference starts at {axis} = {} m, so the {end} start, \
                     {axis} + position[{i}] {sign} position_spread[{i}] = {} m, lies {side} {limit_name} = {} m, \
                     where a flight has crashed before its first step",
                    rounded(p0[i]),
                    rounded(at),
                    number(limit),
                    axis = AXES[i],
                ),
            ));
        }
    }
    Ok(())
}

/// Everything legal in `s` that will not fly as asked, in the order of the file's sections.
pub(super) fn warnings(s: &Scenario) -> Vec<ScenarioWarning> {
    let mut out = Vec::new();
    lift_warnings(s, &mut out);
    hover_warnings(s, &mut out);
    latency_warning(s, &mut out);
    thrust_warning(s, &mut out);
    envelope_warning(s, &mut out);
    out
}

/// The mass scales an episode can draw, lightest and heaviest.
fn mass_scales(r: &Randomize) -> [f64; 2] {
    r.mass_scale.unwrap_or([1.0, 1.0])
}

/// A drawn mass the rotors cannot lift: the rotor limits in newtons stay while the mass grows
/// (`PlantParams::scale_mass`), so a scale at or above the thrust-to-weight ratio cannot hover.
fn lift_warnings(s: &Scenario, out: &mut Vec<ScenarioWarning>) {
    let [lo, hi] = mass_scales(&s.env().randomize);
    let ttw = s.plant().vehicle.thrust_to_weight;
    if hi >= ttw {
        out.push(ScenarioWarning::new(
            "env.randomize.mass_scale",
            format!("[{}, {}]", number(lo), number(hi)),
            format!(
                "draws at or above vehicle.thrust_to_weight = {} weigh more than the rotors can lift at full thrust; \
                 those episodes cannot hover and fall",
                number(ttw)
            ),
        ));
    }
}

/// A believed mass that cannot hold height. On board the controller's mass-normalised
/// collective c becomes thrust m_hat c (`ControllerParams::mass`), so hovering takes
/// c = g m / m_hat, and the height loop of P (32) gives at rest c = g + k_p,z e_z with e_z
/// clamped at `max_pos_err_z`; past the clamp, or past the crash's position-error limit, there
/// is no hover: the vehicle sinks (or climbs) until it crashes.
fn hover_warnings(s: &Scenario, out: &mut Vec<ScenarioWarning>) {
    let c = s.controller();
    let p = s.plant();
    let nominal = p.vehicle.mass;
    let believed = c.mass.unwrap_or(nominal);
    // The rotors give (1 + thrust_error) times what the mixer asks for.
    let gain = if p.actuation == Actuation::Rotors { 1.0 + p.thrust_error } else { 1.0 };
    let g = &c.gains;
    let e_max = g.max_pos_err_z.min(s.crash().max_position_error);
    let authority = g.kp_z * e_max;
    let r = &s.env().randomize;
    for k in mass_scales(r) {
        let mass = nominal * k;
        let need = GRAVITY * (mass / (believed * gain) - 1.0);
        if need.abs() <= authority {
            continue;
        }
        let (key, value) = match (c.mass, r.mass_scale) {
            (Some(m), _) => ("controller.mass", number(m)),
            (None, Some([lo, hi])) => ("env.randomize.mass_scale", format!("[{}, {}]", number(lo), number(hi))),
            (None, None) => ("plant.thrust_error", number(p.thrust_error)),
        };
        let (way, end) = if need > 0.0 { ("sinks", "the ground") } else { ("climbs", "the crash limits") };
        out.push(ScenarioWarning::new(
            key,
            value,
            format!(
                "the controller believes {} kg for a vehicle of {} kg: hovering takes a collective of \
                 g m / m_hat = {} m/s^2, and its height loop adds at most kp_z * min(max_pos_err_z, \
                 crash.max_position_error) = {} m/s^2 to g at rest, so it cannot hold its height: it {way} \
                 until it reaches {end}",
                rounded(believed),
                rounded(mass),
                rounded(GRAVITY + need),
                rounded(authority)
            ),
        ));
        return;
    }
}

/// A compensation longer than every delay the scenario has: the predictor replays commands as
/// if each acted `latency_compensation` after it was sent, so beyond the true delays it
/// predicts a state the vehicle will not be in, and the controller flies that state.
fn latency_warning(s: &Scenario, out: &mut Vec<ScenarioWarning>) {
    let h = s.controller().latency_compensation;
    let p = s.plant();
    let latency = s.env().randomize.latency.map_or(p.latency, |[_, hi]| hi.max(p.latency));
    let sample = if p.estimate.rate_hz > 0.0 { 1.0 / p.estimate.rate_hz } else { 0.0 };
    let period = 1.0 / s.control_hz();
    let delays = latency + p.estimate.delay + sample + period;
    if h <= delays {
        return;
    }
    out.push(ScenarioWarning::new(
        "controller.latency_compensation",
        number(h),
        format!(
            "longer than every delay of the scenario: at most {} s from a state to its command's effect \
             (plant.latency {}, plant.estimate.delay {}, one estimate sample {} and one control period {} s), \
             so the controller flies a state predicted {} s past the one its commands meet; give the \
             scenario's latency, or 0",
            rounded(delays),
            rounded(latency),
            rounded(p.estimate.delay),
            rounded(sample),
            rounded(period),
            rounded(h - delays)
        ),
    ));
}

/// A reference that asks for more collective thrust than the rotors have. The flatness
/// controller needs |a_ref + g z_W| along z_B, P (14) without drag; past the
/// vehicle's most, the mixer saturates and the vehicle falls off the reference.
fn thrust_warning(s: &Scenario, out: &mut Vec<ScenarioWarning>) {
    let reference = s.reference();
    let flight_time = s.warmup() + s.duration();
    let Some((t, need)) = sample_times(reference.period(), flight_time)
        .map(|t| (t, (reference.sample(t).a + GRAVITY * z_world()).norm()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
    else {
        return;
    };
    let [_, heaviest] = mass_scales(&s.env().randomize);
    let most = s.plant().vehicle.collective_max() / heaviest.max(1.0);
    if need <= most {
        return;
    }
    let (key, value) = match s.path() {
        PathSpec::Circle(c) => match &c.ramp {
            Some(r) => ("trajectory.ramp.max_speed", number(r.max_speed)),
            None => ("trajectory.speed", c.speed.map_or("(default)".into(), number)),
        },
        PathSpec::Lemniscate(l) => match &l.ramp {
            Some(r) => ("trajectory.ramp.max_speed", number(r.max_speed)),
            None => ("trajectory.speed", l.speed.map_or("(default)".into(), number)),
        },
        PathSpec::Random(r) => ("trajectory.a_max", number(r.a_max)),
        PathSpec::Hover(_) => return,
    };
    out.push(ScenarioWarning::new(
        key,
        value,
        format!(
            "the reference asks for a collective of |a_ref + g| = {} m/s^2 at t = {} s, before drag, and the \
             vehicle gives at most {} m/s^2 (4 rotors at their maximum over the {}mass): the rotors saturate \
             and the vehicle cannot follow",
            rounded(need),
            rounded(t),
            rounded(most),
            if heaviest > 1.0 { "heaviest drawn " } else { "" }
        ),
    ));
}

/// A random trajectory drawn afresh per episode keeps within `center ± extent`; where that box
/// leaves the flight volume, some episodes' references may too.
fn envelope_warning(s: &Scenario, out: &mut Vec<ScenarioWarning>) {
    let PathSpec::Random(r) = s.path() else {
        return;
    };
    if !s.env().randomize.trajectory_seed.unwrap_or(true) {
        return;
    }
    let crash = s.crash();
    for corner in 0..8 {
        let p = Vec3::from_fn(|i, _| r.center[i] + if corner >> i & 1 == 1 { r.extent[i] } else { -r.extent[i] });
        if let Some((_, why)) = outside(&p, &crash) {
            out.push(ScenarioWarning::new(
                "trajectory.extent",
                vector(r.extent),
                format!(
                    "the envelope of the random trajectories an env draws per episode, center ± extent, reaches \
                     {why}: episodes whose reference goes there crash"
                ),
            ));
            return;
        }
    }
}
