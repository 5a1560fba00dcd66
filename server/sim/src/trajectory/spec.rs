//! TOML-facing descriptions of trajectories and headings, their defaults and their validation.
//!
//! ```toml
//! [trajectory]
//! kind = "circle"            # hover | circle | lemniscate | random
//! center = [0.0, 0.0, 2.0]
//! radius = 1.8
//! speed = 4.0
//! plane = "horizontal"       # horizontal | vertical_xz | vertical_yz
//! direction = "ccw"          # ccw | cw
//! phase = 0.0
//! # instead of a constant speed:  ramp = { max_speed = 5.0, duration = 30.0 }
//! [heading]
//! kind = "constant"          # constant | rate | velocity
//! psi = 0.0
//! ```
//!
//! Error keys are written as `trajectory.<field>` and `heading.<field>`, the tables these
//! specs are read from in a scenario file.

use serde::{Deserialize, Serialize};

use super::circle::{Circle, Plane};
use super::heading::Heading;
use super::hover::Hover;
use super::lemniscate::Lemniscate;
use super::phase::{Direction, PhaseLaw};
use super::random::{RandomParams, RandomSines};
use super::reference::{Motion, Reference};
use crate::frames::Vec3;
use crate::scenario::bounds::{self as b, Bound};

/// Largest accepted `trajectory.terms`: far more than a smooth training signal needs, and it
/// bounds the per-sample cost.
pub const MAX_RANDOM_TERMS: usize = 64;

/// Why a spec could not be built into a [`Reference`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A value outside its allowed range.
    #[error("invalid `{key}` = {value}: {allowed}")]
    InvalidValue {
        /// The offending key, e.g. `trajectory.radius`.
        key: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed, e.g. "must be > 0".
        allowed: String,
    },
    /// Two keys that exclude each other were both given.
    #[error("`{first}` and `{second}` cannot both be given: {hint}")]
    Conflict {
        /// The first key.
        first: &'static str,
        /// The second key.
        second: &'static str,
        /// How to resolve it.
        hint: &'static str,
    },
}

/// The position part of a trajectory, as read from the `[trajectory]` table (tag `kind`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PathSpec {
    /// A fixed point.
    Hover(HoverSpec),
    /// A circle (P §VII-B).
    Circle(CircleSpec),
    /// A horizontal Gerono lemniscate (P §VII-B).
    Lemniscate(LemniscateSpec),
    /// A random smooth sum of sinusoids, for training.
    Random(RandomSpec),
}

impl Default for PathSpec {
    /// Hover at the default position.
    fn default() -> Self {
        PathSpec::Hover(HoverSpec::default())
    }
}

/// Default centre / hover position, m: 2 m above the world origin.
fn default_center() -> [f64; 3] {
    [0.0, 0.0, 2.0]
}

/// `kind = "hover"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HoverSpec {
    /// Position, m (default `[0, 0, 2]`).
    pub position: [f64; 3],
}

impl Default for HoverSpec {
    fn default() -> Self {
        Self { position: default_center() }
    }
}

/// A linear speed ramp from 0 (P Fig. 6–7: 0 to 5 m/s in 30 s, the defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RampSpec {
    /// Speed reached at the end of the ramp, m/s (> 0); for the lemniscate, its maximum speed
    /// along the path.
    pub max_speed: f64,
    /// Ramp duration, s (> 0). The speed holds at `max_speed` afterwards.
    pub duration: f64,
}

impl Default for RampSpec {
    fn default() -> Self {
        Self { max_speed: 5.0, duration: 30.0 }
    }
}

/// `kind = "circle"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CircleSpec {
    /// Centre, m (default `[0, 0, 2]`).
    pub center: [f64; 3],
    /// Radius, m (> 0, default 1.8 as in P §VII-B).
    pub radius: f64,
    /// Constant speed along the path, m/s (> 0). Default 4.0 (P §VII-B) when `ramp` is absent;
    /// must be absent when `ramp` is given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// The circle's plane (default horizontal).
    pub plane: Plane,
    /// Sense of travel (default counter-clockwise).
    pub direction: Direction,
    /// Phase angle at t = 0, rad, measured from the plane's first axis towards its second
    /// (default 0).
    pub phase: f64,
    /// Speed ramp instead of a constant speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp: Option<RampSpec>,
}

impl Default for CircleSpec {
    fn default() -> Self {
        Self {
            center: default_center(),
            radius: 1.8,
            speed: None,
            plane: Plane::default(),
            direction: Direction::default(),
            phase: 0.0,
            ramp: None,
        }
    }
}

/// `kind = "lemniscate"`: `x = a cos(phi)`, `y = a sin(phi) cos(phi)` about `center`, in the
/// horizontal plane, with `phi` increasing from 0 at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LemniscateSpec {
    /// Centre, m (default `[0, 0, 2]`).
    pub center: [f64; 3],
    /// Half-width `a`, m (> 0, default 2.0 as in P §VII-B).
    pub size: f64,
    /// Maximum speed along the path (reached at the crossing), m/s (> 0). Default 4.0, which
    /// with size 2 gives the paper's phi = sqrt(2) t; must be absent when `ramp` is given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Ramp of the maximum speed instead of a constant one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp: Option<RampSpec>,
}

impl Default for LemniscateSpec {
    fn default() -> Self {
        Self { center: default_center(), size: 2.0, speed: None, ramp: None }
    }
}

/// `kind = "random"`: per axis a sum of `terms` sinusoids about `center`, drawn from `seed`.
///
/// The same seed with the same spec always gives the identical trajectory. The position stays
/// in the box `center +- extent`, and the speed and acceleration never exceed `v_max` and
/// `a_max` (amplitudes are scaled down together until guaranteed bounds hold).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomSpec {
    /// Centre, m (default `[0, 0, 2]`).
    pub center: [f64; 3],
    /// Half-widths of the box per axis, m (>= 0, default `[1.5, 1.5, 0.5]`).
    pub extent: [f64; 3],
    /// Sinusoids per axis (1 ..= [`MAX_RANDOM_TERMS`], default 3).
    #[serde(deserialize_with = "terms")]
    pub terms: usize,
    /// Shortest period, s (> 0, default 2).
    pub min_period: f64,
    /// Longest period, s (>= `min_period`, default 10).
    pub max_period: f64,
    /// Speed bound, m/s (> 0, default 4).
    pub v_max: f64,
    /// Acceleration bound, m/s^2 (> 0, default 6).
    pub a_max: f64,
    /// RNG seed (default 0); [`PathSpec::build_with_seed`] overrides it.
    pub seed: u64,
}

/// Decodes `terms` from any TOML integer: inside the internally tagged `[trajectory]` table
/// serde's own error for a negative one would not name the key. The range is checked later,
/// with the other values.
fn terms<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let n = i64::deserialize(d)?;
    usize::try_from(n)
        .map_err(|_| serde::de::Error::custom(format!("`{}` = {n}: {}", b::TERMS.key, b::TERMS.allowed())))
}

impl Default for RandomSpec {
    fn default() -> Self {
        Self {
            center: default_center(),
            extent: [1.5, 1.5, 0.5],
            terms: 3,
            min_period: 2.0,
            max_period: 10.0,
            v_max: 4.0,
            a_max: 6.0,
            seed: 0,
        }
    }
}

/// The heading, as read from the `[heading]` table (tag `kind`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum HeadingSpec {
    /// A fixed heading.
    Constant {
        /// Heading, rad (default 0).
        #[serde(default)]
        psi: f64,
    },
    /// A constant heading rate: `psi = psi0 + rate t`, not wrapped.
    Rate {
        /// Heading at t = 0, rad (default 0).
        #[serde(default)]
        psi0: f64,
        /// Heading rate, rad/s (required).
        rate: f64,
    },
    /// Along the horizontal velocity, `psi = atan2(v_y, v_x)`. While the horizontal speed is
    /// below 1e-3 m/s (hover, the start of a ramp, the top of a vertical circle) the heading
    /// is 0 with zero derivatives, so it jumps there. (An empty struct variant so that unknown
    /// keys are rejected as for the others.)
    Velocity {},
}

impl Default for HeadingSpec {
    /// A constant heading of 0.
    fn default() -> Self {
        HeadingSpec::Constant { psi: 0.0 }
    }
}

impl HeadingSpec {
    /// Validates the heading.
    fn build(&self) -> Result<Heading, TrajectoryError> {
        Ok(match *self {
            HeadingSpec::Constant { psi } => Heading::Constant { psi: within(&b::PSI, psi)? },
            HeadingSpec::Rate { psi0, rate } => {
                Heading::Rate { psi0: within(&b::PSI0, psi0)?, rate: within(&b::HEADING_RATE, rate)? }
            }
            HeadingSpec::Velocity {} => Heading::Velocity,
        })
    }
}

impl PathSpec {
    /// Validates the spec and builds the reference it describes, with `heading`.
    pub fn build(&self, heading: &HeadingSpec) -> Result<Reference, TrajectoryError> {
        let seed = match self {
            PathSpec::Random(spec) => spec.seed,
            _ => 0,
        };
        self.build_with_seed(heading, seed)
    }

    /// As [`build`](Self::build), with `seed` in place of a random spec's `seed` (so an
    /// environment can draw a new trajectory per reset); other kinds ignore it.
    pub fn build_with_seed(&self, heading: &HeadingSpec, seed: u64) -> Result<Reference, TrajectoryError> {
        let heading = heading.build()?;
        let motion = match self {
            PathSpec::Hover(spec) => Motion::Hover(Hover::new(point(&POSITION_KEYS, &b::POSITION, spec.position)?)),
            PathSpec::Circle(spec) => {
                let center = point(&CENTER_KEYS, &b::CENTER, spec.center)?;
                let radius = within(&b::RADIUS, spec.radius)?;
                let phase = within(&b::PHASE, spec.phase)?;
                let circle = Circle::new(center, radius, spec.plane);
                // The speed along a circle is r |theta'|.
                let law = phase_law(spec.speed, spec.ramp, phase, spec.direction.sign() / radius)?;
                Motion::Circle(circle, law)
            }
            PathSpec::Lemniscate(spec) => {
                let center = point(&CENTER_KEYS, &b::CENTER, spec.center)?;
                let size = within(&b::SIZE, spec.size)?;
                let curve = Lemniscate::new(center, size);
                // `speed` is the maximum speed, a sqrt(2) |phi'| (P §VII-B: a = 2, speed 4
                // gives phi' = sqrt(2)).
                let law = phase_law(spec.speed, spec.ramp, 0.0, 1.0 / curve.max_speed_per_phase_rate())?;
                Motion::Lemniscate(curve, law)
            }
            PathSpec::Random(spec) => Motion::Random(RandomSines::draw(&spec.validate()?, seed)),
        };
        Ok(Reference::new(motion, heading))
    }
}

impl RandomSpec {
    /// Checks every field and returns the draw's parameters.
    fn validate(&self) -> Result<RandomParams, TrajectoryError> {
        const EXTENT_KEYS: [&str; 3] = ["trajectory.extent[0]", "trajectory.extent[1]", "trajectory.extent[2]"];
        let center = point(&CENTER_KEYS, &b::CENTER, self.center)?;
        point(&EXTENT_KEYS, &b::EXTENT, self.extent)?;
        // The bound's top is MAX_RANDOM_TERMS: each term is evaluated per axis at every sample.
        within(&b::TERMS, self.terms as f64)?;
        let min_period = within(&b::MIN_PERIOD, self.min_period)?;
        let max_period = within(&b::MAX_PERIOD, self.max_period)?;
        if min_period > max_period {
            return Err(TrajectoryError::InvalidValue {
                key: "trajectory.min_period",
                value: min_period,
                allowed: format!("must be <= trajectory.max_period ({max_period})"),
            });
        }
        Ok(RandomParams {
            center,
            extent: self.extent,
            terms: self.terms,
            min_period,
            max_period,
            v_max: within(&b::V_MAX, self.v_max)?,
            a_max: within(&b::A_MAX, self.a_max)?,
        })
    }
}

/// Default constant speed for the circle and the lemniscate, m/s (P §VII-B).
pub(crate) const DEFAULT_SPEED: f64 = 4.0;

/// The phase law for a constant `speed` or a `ramp`, where `rate_per_speed` converts a speed
/// (m/s) into a signed phase rate (rad/s).
fn phase_law(
    speed: Option<f64>,
    ramp: Option<RampSpec>,
    theta0: f64,
    rate_per_speed: f64,
) -> Result<PhaseLaw, TrajectoryError> {
    match (speed, ramp) {
        (Some(_), Some(_)) => Err(TrajectoryError::Conflict {
            first: "trajectory.speed",
            second: "trajectory.ramp",
            hint: "give a constant speed or a ramp, not both",
        }),
        (speed, None) => {
            let speed = within(&b::SPEED, speed.unwrap_or(DEFAULT_SPEED))?;
            Ok(PhaseLaw::Constant { theta0, rate: speed * rate_per_speed })
        }
        (None, Some(ramp)) => {
            let max_speed = within(&b::RAMP_MAX_SPEED, ramp.max_speed)?;
            let duration = within(&b::RAMP_DURATION, ramp.duration)?;
            Ok(PhaseLaw::Ramp { theta0, rate_max: max_speed * rate_per_speed, duration })
        }
    }
}

const CENTER_KEYS: [&str; 3] = ["trajectory.center[0]", "trajectory.center[1]", "trajectory.center[2]"];
const POSITION_KEYS: [&str; 3] = ["trajectory.position[0]", "trajectory.position[1]", "trajectory.position[2]"];

/// `value` if `bound` (from `scenario::bounds`) holds it, else an error naming its key.
fn within(bound: &Bound, value: f64) -> Result<f64, TrajectoryError> {
    within_as(bound.key, bound, value)
}

fn within_as(key: &'static str, bound: &Bound, value: f64) -> Result<f64, TrajectoryError> {
    if bound.contains(value) {
        Ok(value)
    } else {
        Err(TrajectoryError::InvalidValue { key, value, allowed: bound.allowed() })
    }
}

/// A point (or per-axis sizes) whose every component `bound` holds; `keys` name the components.
fn point(keys: &[&'static str; 3], bound: &Bound, xyz: [f64; 3]) -> Result<Vec3, TrajectoryError> {
    for (key, value) in keys.iter().zip(xyz) {
        within_as(key, bound, value)?;
    }
    Ok(Vec3::from(xyz))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two tables of a scenario file this module reads.
    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct File {
        trajectory: PathSpec,
        #[serde(default)]
        heading: HeadingSpec,
    }

    fn parse(text: &str) -> Result<File, toml::de::Error> {
        toml::from_str(text)
    }

    fn parse_ok(text: &str) -> File {
        match parse(text) {
            Ok(file) => file,
            Err(err) => panic!("should parse: {err}"),
        }
    }

    fn build_err(file: &File) -> TrajectoryError {
        match file.trajectory.build(&file.heading) {
            Ok(reference) => panic!("should fail, built {reference:?}"),
            Err(err) => err,
        }
    }

    #[test]
    fn spec_parses_the_documented_circle_example() {
        let file = parse_ok(
            r#"
            [trajectory]
            kind = "circle"
            center = [0.0, 0.0, 2.0]
            radius = 1.8
            speed = 4.0
            plane = "vertical_xz"
            direction = "cw"
            phase = 0.5
            [heading]
            kind = "constant"
            psi = 0.25
            "#,
        );
        let expected = File {
            trajectory: PathSpec::Circle(CircleSpec {
                speed: Some(4.0),
                plane: Plane::VerticalXz,
                direction: Direction::Cw,
                phase: 0.5,
                ..CircleSpec::default()
            }),
            heading: HeadingSpec::Constant { psi: 0.25 },
        };
        assert_eq!(file, expected);
        assert!(file.trajectory.build(&file.heading).is_ok());
    }

    #[test]
    fn spec_short_files_use_defaults() {
        let file = parse_ok("[trajectory]\nkind = \"lemniscate\"\n");
        assert_eq!(file.trajectory, PathSpec::Lemniscate(LemniscateSpec::default()));
        assert_eq!(file.heading, HeadingSpec::default());
        let reference = file.trajectory.build(&file.heading);
        let period = reference.ok().and_then(|r| r.period()).unwrap_or(f64::NAN);
        assert!((period - std::f64::consts::TAU / std::f64::consts::SQRT_2).abs() < 1e-12);

        let file = parse_ok("[trajectory]\nkind = \"random\"\n[heading]\nkind = \"velocity\"\n");
        assert_eq!(file.trajectory, PathSpec::Random(RandomSpec::default()));
        assert_eq!(file.heading, HeadingSpec::Velocity {});

        let file = parse_ok("[trajectory]\nkind = \"hover\"\n[heading]\nkind = \"rate\"\nrate = 0.1\n");
        assert_eq!(file.trajectory, PathSpec::Hover(HoverSpec::default()));
        assert_eq!(file.heading, HeadingSpec::Rate { psi0: 0.0, rate: 0.1 });
    }

    #[test]
    fn spec_parses_ramp_inline_table_with_defaults() {
        let file = parse_ok("[trajectory]\nkind = \"circle\"\nramp = { max_speed = 3.0 }\n");
        let PathSpec::Circle(spec) = &file.trajectory else {
            panic!("expected a circle, got {:?}", file.trajectory);
        };
        assert_eq!(spec.ramp, Some(RampSpec { max_speed: 3.0, duration: 30.0 }));
        assert_eq!(spec.speed, None);
    }

    #[test]
    fn spec_unknown_trajectory_key_fails_naming_the_key() {
        let err = match parse("[trajectory]\nkind = \"circle\"\nradiuss = 2.0\n") {
            Ok(file) => panic!("should fail, parsed {file:?}"),
            Err(err) => err.to_string(),
        };
        assert!(err.contains("radiuss"), "{err}");
    }

    #[test]
    fn spec_unknown_heading_and_ramp_keys_fail_naming_the_key() {
        let cases = [
            ("[trajectory]\nkind = \"hover\"\n[heading]\nkind = \"constant\"\nyaw = 1.0\n", "yaw"),
            ("[trajectory]\nkind = \"hover\"\n[heading]\nkind = \"velocity\"\npsi = 1.0\n", "psi"),
            ("[trajectory]\nkind = \"circle\"\nramp = { max_speed = 3.0, time = 2.0 }\n", "time"),
            ("[trajectory]\nkind = \"spiral\"\n", "spiral"),
        ];
        for (text, key) in cases {
            let err = match parse(text) {
                Ok(file) => panic!("should fail, parsed {file:?}"),
                Err(err) => err.to_string(),
            };
            assert!(err.contains(key), "{key}: {err}");
        }
    }

    #[test]
    fn spec_negative_radius_fails_naming_trajectory_radius() {
        let file = parse_ok("[trajectory]\nkind = \"circle\"\nradius = -1.0\n");
        let err = build_err(&file);
        assert!(matches!(err, TrajectoryError::InvalidValue { key: "trajectory.radius", value: -1.0, .. }));
        let message = err.to_string();
        assert!(message.contains("trajectory.radius"), "{message}");
        assert!(message.contains("-1"), "{message}");
        assert!(message.contains("> 0"), "{message}");
    }

    #[test]
    fn spec_speed_and_ramp_together_are_rejected() {
        for kind in ["circle", "lemniscate"] {
            let file =
                parse_ok(&format!("[trajectory]\nkind = \"{kind}\"\nspeed = 4.0\nramp = {{ max_speed = 5.0 }}\n"));
            let message = build_err(&file).to_string();
            assert!(message.contains("trajectory.speed"), "{message}");
            assert!(message.contains("trajectory.ramp"), "{message}");
        }
    }

    #[test]
    fn spec_rejects_out_of_range_values_naming_the_key() {
        let cases = [
            ("kind = \"circle\"\nspeed = 0.0", "trajectory.speed"),
            ("kind = \"circle\"\ncenter = [0.0, nan, 1.0]", "trajectory.center"),
            ("kind = \"circle\"\nphase = inf", "trajectory.phase"),
            ("kind = \"circle\"\nramp = { duration = 0.0 }", "trajectory.ramp.duration"),
            ("kind = \"circle\"\nramp = { max_speed = -2.0 }", "trajectory.ramp.max_speed"),
            ("kind = \"lemniscate\"\nsize = 0.0", "trajectory.size"),
            ("kind = \"lemniscate\"\nspeed = nan", "trajectory.speed"),
            ("kind = \"hover\"\nposition = [inf, 0.0, 0.0]", "trajectory.position"),
            ("kind = \"random\"\nmin_period = 5.0\nmax_period = 4.0", "trajectory.min_period"),
            ("kind = \"random\"\nmin_period = 0.0", "trajectory.min_period"),
            ("kind = \"random\"\nterms = 0", "trajectory.terms"),
            ("kind = \"random\"\nextent = [1.0, -1.0, 0.0]", "trajectory.extent[1]"),
            ("kind = \"random\"\nv_max = 0.0", "trajectory.v_max"),
            ("kind = \"random\"\na_max = -1.0", "trajectory.a_max"),
        ];
        for (body, key) in cases {
            let file = parse_ok(&format!("[trajectory]\n{body}\n"));
            let message = build_err(&file).to_string();
            assert!(message.contains(key), "{key}: {message}");
        }
        let heading = HeadingSpec::Rate { psi0: 0.0, rate: f64::NAN };
        let err = PathSpec::default().build(&heading).err().map(|e| e.to_string());
        assert!(err.is_some_and(|m| m.contains("heading.rate")));
    }

    #[test]
    fn spec_serialises_and_parses_back_to_the_same_value() {
        let originals = [
            File {
                trajectory: PathSpec::Circle(CircleSpec { ramp: Some(RampSpec::default()), ..CircleSpec::default() }),
                heading: HeadingSpec::Velocity {},
            },
            File {
                trajectory: PathSpec::Random(RandomSpec { seed: 17, ..RandomSpec::default() }),
                heading: HeadingSpec::Rate { psi0: 1.0, rate: -0.5 },
            },
            File {
                trajectory: PathSpec::Lemniscate(LemniscateSpec { speed: Some(3.0), ..LemniscateSpec::default() }),
                heading: HeadingSpec::default(),
            },
        ];
        for original in originals {
            let text = match toml::to_string(&original) {
                Ok(text) => text,
                Err(err) => panic!("should serialise: {err}"),
            };
            assert_eq!(parse_ok(&text), original, "{text}");
        }
    }

    #[test]
    fn spec_build_with_seed_overrides_the_spec_seed() {
        let spec = PathSpec::Random(RandomSpec { seed: 5, ..RandomSpec::default() });
        let heading = HeadingSpec::default();
        let from_spec = spec.build(&heading).ok();
        let same = spec.build_with_seed(&heading, 5).ok();
        let other = spec.build_with_seed(&heading, 6).ok();
        assert!(from_spec.is_some());
        assert_eq!(from_spec, same);
        assert_ne!(from_spec, other);
    }
}
