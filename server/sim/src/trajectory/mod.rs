//! Reference trajectories of the flat outputs (P §IV, §VII-B; docs/reference-choices.md, Trajectories): hover, circle,
//! Gerono lemniscate and a random smooth family, flown at constant speed or along a speed
//! ramp, with a chosen heading.
//!
//! Build a [`Reference`] from a [`PathSpec`] and a [`HeadingSpec`] (both read from TOML), then
//! call [`Reference::sample`] at any time.

mod circle;
mod flat_output;
mod heading;
mod hover;
mod lemniscate;
mod phase;
mod random;
mod reference;
mod spec;

pub(crate) use random::TERM_BYTES as RANDOM_TERM_BYTES;
pub(crate) use spec::DEFAULT_SPEED;

pub use circle::Plane;
pub use flat_output::FlatOutput;
pub use phase::Direction;
pub use reference::Reference;
pub use spec::{
    CircleSpec, HeadingSpec, HoverSpec, LemniscateSpec, MAX_RANDOM_TERMS, PathSpec, RampSpec, RandomSpec,
    TrajectoryError,
};
