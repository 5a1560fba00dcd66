//! The `[trajectory]` table as a whole: which kind of path it describes, how a spec is built
//! into a [`Reference`], and the error and range checks that every kind's spec shares.
//!
//! Each kind's schema, defaults and checks sit beside its geometry: [`HoverSpec`] in
//! `hover.rs`, [`CircleSpec`] in `circle.rs`, [`LemniscateSpec`] in `lemniscate.rs`,
//! [`RandomSpec`] in `random.rs`, the speed [`RampSpec`] of the closed paths in `phase.rs`,
//! and the `[heading]` table's [`HeadingSpec`] in `heading.rs`.
//!
//! ```toml
//! [trajectory]
//! kind = "circle"            # hover | circle | lemniscate | random
//! center = [0.0, 0.0, 2.0]
//! radius = 1.8
//! speed = 4.0
//! plane = "horizontal"       # horizontal | vertical_xz | vertical_yz
//! # or a tilted plane:  tilt = 0.8, tilt_axis = 0.0  (rad; tilt = pi/2 is vertical)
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

use serde::{Deserialize, Deserializer, Serialize};

use super::circle::CircleSpec;
use super::heading::HeadingSpec;
use super::hover::HoverSpec;
use super::lemniscate::LemniscateSpec;
use super::random::RandomSpec;
use super::reference::{Motion, Reference};
use crate::frames::Vec3;
use crate::scenario::bounds::Bound;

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

impl PathSpec {
    /// Whether the path ramps its speed (P Fig. 6-7), rather than flying one speed.
    pub fn ramps(&self) -> bool {
        match self {
            PathSpec::Circle(c) => c.ramp.is_some(),
            PathSpec::Lemniscate(l) => l.ramp.is_some(),
            PathSpec::Hover(_) | PathSpec::Random(_) => false,
        }
    }
}

impl Default for PathSpec {
    /// Hover at the default position.
    fn default() -> Self {
        PathSpec::Hover(HoverSpec::default())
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
        // The heading is checked before the path.
        let heading = heading.build()?;
        let motion = match self {
            PathSpec::Hover(spec) => Motion::Hover(spec.build()?),
            PathSpec::Circle(spec) => {
                let (circle, law) = spec.build()?;
                Motion::Circle(circle, law)
            }
            PathSpec::Lemniscate(spec) => {
                let (curve, law) = spec.build()?;
                Motion::Lemniscate(curve, law)
            }
            PathSpec::Random(spec) => Motion::Random(spec.build(seed)?),
        };
        Ok(Reference::new(motion, heading))
    }

    /// Decodes `keys`, a `[trajectory]` table without its `kind`, as the spec of `kind`;
    /// `None` for an unknown kind. Serde reads a tagged table whole before it looks at the
    /// kind, so an error inside it names neither the key nor its line; decoding the kind's
    /// spec alone names both.
    pub(crate) fn decode_keys<'de, D: Deserializer<'de>>(kind: &str, keys: D) -> Option<Decoded<D::Error>> {
        Some(match kind {
            "hover" => decode::<HoverSpec, D>(keys),
            "circle" => decode::<CircleSpec, D>(keys),
            "lemniscate" => decode::<LemniscateSpec, D>(keys),
            "random" => decode::<RandomSpec, D>(keys),
            _ => return None,
        })
    }
}

/// What [`PathSpec::decode_keys`] and `HeadingSpec::decode_keys` find: nothing, or the first
/// error with the path of the key inside the table.
pub(crate) type Decoded<E> = Result<(), serde_path_to_error::Error<E>>;

/// Decodes a `T` from `keys` only for its error.
pub(super) fn decode<'de, T: Deserialize<'de>, D: Deserializer<'de>>(keys: D) -> Decoded<D::Error> {
    serde_path_to_error::deserialize::<D, T>(keys).map(drop)
}

/// Default centre / hover position, m: 2 m above the world origin.
pub(super) fn default_center() -> [f64; 3] {
    [0.0, 0.0, 2.0]
}

/// The components of `center`, shared by the circle, the lemniscate and the random kind.
pub(super) const CENTER_KEYS: [&str; 3] = ["trajectory.center[0]", "trajectory.center[1]", "trajectory.center[2]"];

/// `value` if `bound` (from `scenario::bounds`) holds it, else an error naming its key.
pub(super) fn within(bound: &Bound, value: f64) -> Result<f64, TrajectoryError> {
    within_as(bound.key, bound, value)
}

/// As [`within`], naming `key` (a component of an array key) instead of the bound's.
fn within_as(key: &'static str, bound: &Bound, value: f64) -> Result<f64, TrajectoryError> {
    if bound.contains(value) {
        Ok(value)
    } else {
        Err(TrajectoryError::InvalidValue { key, value, allowed: bound.allowed() })
    }
}

/// A point (or per-axis sizes) whose every component `bound` holds; `keys` name the components.
pub(super) fn point(keys: &[&'static str; 3], bound: &Bound, xyz: [f64; 3]) -> Result<Vec3, TrajectoryError> {
    for (key, value) in keys.iter().zip(xyz) {
        within_as(key, bound, value)?;
    }
    Ok(Vec3::from(xyz))
}

#[cfg(test)]
mod tests {
    use super::super::{Direction, Plane, RampSpec};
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

    /// `decode_keys` knows every kind the tagged tables have, and decodes their keys as the
    /// table does.
    #[test]
    fn decode_keys_knows_every_kind() {
        let paths = [
            PathSpec::Hover(HoverSpec::default()),
            PathSpec::Circle(CircleSpec { ramp: Some(RampSpec::default()), ..CircleSpec::default() }),
            PathSpec::Lemniscate(LemniscateSpec { speed: Some(3.0), ..LemniscateSpec::default() }),
            PathSpec::Random(RandomSpec::default()),
        ];
        let headings = [HeadingSpec::default(), HeadingSpec::Rate { psi0: 1.0, rate: -0.5 }, HeadingSpec::Velocity {}];
        fn kind_and_keys<T: Serialize>(spec: &T) -> (String, toml::Value) {
            let Ok(toml::Value::Table(mut table)) = toml::Value::try_from(spec) else {
                panic!("a spec serialises to a table");
            };
            let kind = table.remove("kind").and_then(|k| k.as_str().map(str::to_owned)).unwrap_or_default();
            (kind, toml::Value::Table(table))
        }
        for path in paths {
            let (kind, keys) = kind_and_keys(&path);
            let decoded = PathSpec::decode_keys(&kind, keys).map(|r| r.map_err(|e| e.to_string()));
            assert_eq!(decoded, Some(Ok(())), "{kind}");
        }
        for heading in headings {
            let (kind, keys) = kind_and_keys(&heading);
            let decoded = HeadingSpec::decode_keys(&kind, keys).map(|r| r.map_err(|e| e.to_string()));
            assert_eq!(decoded, Some(Ok(())), "{kind}");
        }
        assert!(PathSpec::decode_keys("spiral", toml::Value::Table(toml::Table::new())).is_none());
        assert!(HeadingSpec::decode_keys("spin", toml::Value::Table(toml::Table::new())).is_none());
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
