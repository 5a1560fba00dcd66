//! Scenarios: a TOML file that describes an episode completely (vehicle, plant effects, controller,
//! trajectory, rates, duration, seed). Parsing is strict: an unknown key or a bad value is an
//! error naming the source, the key and what is allowed.
//!
//! Reading is two stages: serde decodes the text into [`ScenarioFile`] (types and unknown
//! keys), then each section's `validate`, beside its type, checks the values against
//! [`bounds`] and against each other. Every number has a finite range and the products that
//! multiply one env's work have caps, so a scenario from an untrusted client costs a bounded
//! amount; [`Scenario::cost`] says how much.

pub mod bounds;
mod cost;
mod env_spec;
mod error;
mod feasibility;
mod printable;
mod schema;

pub use cost::ScenarioCost;
pub use env_spec::{ActionMode, AttitudeRepr, CtbrLimits, EnvSpec, Randomize, ResidualBounds, RewardWeights};
pub use error::ScenarioError;
pub use feasibility::ScenarioWarning;
pub use printable::first_unprintable;
pub use schema::{ControllerSpec, ControllerVariant, EpisodeSpec, PlantPreset, PlantSpec, ScenarioFile};

pub(crate) use error::{Invalid, number, rounded};

use bounds::{self as b, Limit};

use crate::control::{ControllerParams, DragCoefficients};
use crate::crash::CrashLimits;
use crate::flight::Flight;
use crate::initial::InitialOffset;
use crate::plant::PlantParams;
use crate::trajectory::{HeadingSpec, PathSpec, Reference};

/// A validated scenario, ready to fly.
///
/// The decoded [`ScenarioFile`] is turned once into a `Scenario` by
/// [`from_file`](Self::from_file) (or [`from_toml`](Self::from_toml)), which checks every
/// value; the fields are private, so what was checked stays so. Read them through the
/// accessors; [`set_controller`](Self::set_controller) and [`set_episode`](Self::set_episode), which
/// check what they change, are the only ways to change a scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name.
    name: String,
    /// What it is for.
    description: String,
    /// Seeds noise, wind and random trajectories.
    seed: u64,
    /// The plant, with the vehicle inside.
    plant: PlantParams,
    /// Controller variant as written (for reports).
    variant: ControllerVariant,
    /// The controller's drag model and gains (drag zero for `no-drag`).
    controller: ControllerParams,
    /// Control rate, Hz.
    control_hz: f64,
    /// The path as written, kept so that randomised copies can be built per seed.
    path: PathSpec,
    /// The heading as written.
    heading: HeadingSpec,
    /// The built reference.
    reference: Reference,
    /// Warm-up before the metrics start, s.
    warmup: f64,
    /// Measured flight time after the warm-up, s.
    duration: f64,
    /// Crash limits.
    crash: CrashLimits,
    initial: InitialOffset,
    /// The RL environment's settings.
    env: EnvSpec,
    /// The decoded file, for echoing the configuration.
    file: ScenarioFile,
}

impl Scenario {
    /// Parses and validates scenario text. `source_name` (a path or a built-in name) appears
    /// in every error.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let file = parse(text, source_name)?;
        resolve(file).map_err(|e| e.in_text(source_name, text))
    }

    /// Validates an already decoded file.
    pub fn from_file(file: ScenarioFile, source_name: &str) -> Result<Self, ScenarioError> {
        resolve(file).map_err(|e| e.in_source(source_name))
    }

    /// Short name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What it is for.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Seeds noise, wind and random trajectories.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The plant, with the vehicle inside.
    pub fn plant(&self) -> &PlantParams {
        &self.plant
    }

    /// Controller variant (for reports); [`set_controller`](Self::set_controller) switches it.
    pub fn variant(&self) -> ControllerVariant {
        self.variant
    }

    /// The controller's drag model and gains (drag zero for `no-drag`).
    pub fn controller(&self) -> ControllerParams {
        self.controller
    }

    /// Control rate, Hz.
    pub fn control_hz(&self) -> f64 {
        self.control_hz
    }

    /// The path as written, kept so that randomised copies can be built per seed.
    pub fn path(&self) -> &PathSpec {
        &self.path
    }

    /// The heading as written.
    pub fn heading(&self) -> &HeadingSpec {
        &self.heading
    }

    /// The reference built from [`path`](Self::path) and [`heading`](Self::heading).
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Warm-up before the metrics start, s.
    pub fn warmup(&self) -> f64 {
        self.warmup
    }

    /// Measured flight time after the warm-up, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Crash limits.
    pub fn crash(&self) -> CrashLimits {
        self.crash
    }

    /// The RL environment's settings.
    pub fn env(&self) -> &EnvSpec {
        &self.env
    }

    /// The decoded file, for echoing the configuration. [`set_controller`](Self::set_controller)
    /// writes new drag coefficients into it; the variant stays as written.
    pub fn file(&self) -> &ScenarioFile {
        &self.file
    }

    /// Switches the controller variant, keeping the scenario's gains. `drag` replaces the
    /// coefficients of the drag-aware variant.
    pub fn set_controller(&mut self, variant: ControllerVariant, drag: Option<DragCoefficients>) {
        self.variant = variant;
        if let Some(d) = drag {
            self.file.controller.drag = d;
        }
        self.controller.drag = variant.drag(self.file.controller.drag);
    }

    /// Replaces the `[episode]` section: the warm-up and the measured time, checked as in a file
    /// (each key's range, loops only on a periodic trajectory, and the cap on the episode's
    /// control steps). An error names the scenario's name as its source and leaves the
    /// scenario unchanged.
    pub fn set_episode(&mut self, episode: EpisodeSpec) -> Result<(), ScenarioError> {
        let (warmup, duration) = episode_times(&episode, self.reference.period(), self.control_hz)
            .and_then(|times| {
                feasibility::check_reference_in_volume(&self.path, &self.reference, times.0 + times.1, &self.crash)?;
                Ok(times)
            })
            .map_err(|e| e.in_source(&self.name))?;
        self.warmup = warmup;
        self.duration = duration;
        self.file.episode = episode;
        Ok(())
    }

    /// What is legal in this scenario but will not fly as asked (`docs/scenarios.md#what-cannot-fly`):
    /// empty for a scenario that can. `quadzen fly` and `eval` print them, and a `make` reply
    /// carries them to the client.
    pub fn warnings(&self) -> Vec<ScenarioWarning> {
        feasibility::warnings(self)
    }

    /// A flight of this scenario, reset with its seed.
    pub fn flight(&self) -> Flight {
        let mut f =
            Flight::new(self.plant.clone(), self.controller, self.reference.clone(), self.control_hz, self.crash);
        f.set_initial(self.initial);
        f.reset(self.seed);
        f
    }

    /// Number of control steps in warm-up plus duration.
    pub fn total_steps(&self) -> usize {
        episode_steps(self.warmup, self.duration, self.control_hz) as usize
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
            message: hint(e.message().trim()),
        }
    };
    let de = toml::Deserializer::parse(text).map_err(|e| parse_error(".".into(), &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        match tagged_table_error(text, &key) {
            Some((key, inner)) => parse_error(key, &inner),
            None => parse_error(key, e.inner()),
        }
    })
}

/// A parser message with what to write where serde's own words name a Rust type: drag was
/// once an array plus `kh` in `[plant]`, and serde calls the table a struct of 4 elements.
fn hint(message: &str) -> String {
    if message.contains("DragCoefficients") {
        format!("{message}; drag is a table: drag = {{ dx = 0.5, dy = 0.3, dz = 0.0, kh = 0.009 }}")
    } else {
        message.to_string()
    }
}

/// The error inside the tagged table `[trajectory]` or `[heading]` (`table`), with its dotted
/// key and position. Serde reads a tagged table whole before it looks at its `kind`, so its
/// own error names only the table, at the table's first line; this decodes the table's keys
/// again as the spec of its kind. `None` when `table` is another key, or the kind itself is
/// what is wrong.
fn tagged_table_error(text: &str, table: &str) -> Option<(String, toml::de::Error)> {
    let decode_keys = match table {
        "trajectory" => PathSpec::decode_keys,
        "heading" => HeadingSpec::decode_keys,
        _ => return None,
    };
    let root = toml::de::DeTable::parse(text).ok()?.into_inner();
    let value = root.get(table)?;
    let mut keys = value.get_ref().as_table()?.clone();
    let kind = keys.remove("kind")?.into_inner();
    let keys = toml::Spanned::new(value.span(), toml::de::DeValue::Table(keys));
    let e = decode_keys(kind.as_str()?, toml::de::ValueDeserializer::from(keys))?.err()?;
    let key = if e.path().iter().next().is_some() { format!("{table}.{}", e.path()) } else { table.to_string() };
    Some((key, e.into_inner()))
}

fn resolve(file: ScenarioFile) -> Result<Scenario, Invalid> {
    file.validate_text()?;
    let plant = file.plant.resolve(&file.vehicle)?;
    let c = &file.controller;
    c.validate(plant.rate_loop.rate_hz)?;
    let controller = c.params();

    let reference = file.trajectory.build(&file.heading)?;

    let (warmup, duration) = episode_times(&file.episode, reference.period(), c.rate_hz)?;
    file.env.validate()?;
    check_commands_in_flight(b::LATENCY.key, plant.latency, c.rate_hz)?;
    if let Some([_, hi]) = file.env.randomize.latency {
        check_commands_in_flight(b::RANDOMIZE_LATENCY.key, hi, c.rate_hz)?;
    }
    // The predictor keeps the commands sent within the compensated latency, as the plant's
    // latency queue keeps those within the latency.
    check_commands_in_flight(b::LATENCY_COMPENSATION.key, c.latency_compensation, c.rate_hz)?;
    file.crash.validate()?;
    file.initial.validate(file.crash.max_position_error)?;
    feasibility::check_reference_in_volume(&file.trajectory, &reference, warmup + duration, &file.crash)?;
    feasibility::check_start_in_volume(&file.initial, &reference, &file.crash)?;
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
        crash: file.crash,
        initial: file.initial,
        env: file.env.clone(),
        file,
    })
}

/// The warm-up and the measured time of `episode`, s, on a trajectory of `period` flown at
/// `control_hz`.
fn episode_times(episode: &EpisodeSpec, period: Option<f64>, control_hz: f64) -> Result<(f64, f64), Invalid> {
    let (warmup, duration) = episode.resolve(period)?;
    check_episode_steps(episode, warmup, duration, control_hz)?;
    Ok((warmup, duration))
}

/// Control steps of warm-up plus duration, as `Scenario::total_steps` counts them; a float
/// so that a check can compare counts too large for an integer.
fn episode_steps(warmup: f64, duration: f64, control_hz: f64) -> f64 {
    ((warmup + duration) * control_hz).round()
}

fn check_episode_steps(episode: &EpisodeSpec, warmup: f64, duration: f64, control_hz: f64) -> Result<(), Invalid> {
    let Limit { name, max } = b::CONTROL_STEPS_PER_EPISODE;
    let steps = episode_steps(warmup, duration, control_hz);
    if steps <= max as f64 {
        return Ok(());
    }
    let (key, value) = episode.length_key();
    Err(Invalid::number(
        key,
        value,
        format!(
            "at most {max} {name} in warm-up plus duration: {} s at controller.rate_hz = {} Hz, where this gives {}",
            rounded(max as f64 / control_hz),
            number(control_hz),
            rounded(steps)
        ),
    ))
}

/// A latency of `latency` s at the control rate keeps `latency * control_hz` commands queued
/// per env.
fn check_commands_in_flight(key: &str, latency: f64, control_hz: f64) -> Result<(), Invalid> {
    let Limit { name, max } = b::COMMANDS_IN_FLIGHT;
    if latency * control_hz <= max as f64 {
        return Ok(());
    }
    Err(Invalid::number(
        key,
        latency,
        format!(
            "a delay in s of at most {max} control periods ({} s at controller.rate_hz = {} Hz): at most {max} {name}",
            rounded(max as f64 / control_hz),
            number(control_hz)
        ),
    ))
}
