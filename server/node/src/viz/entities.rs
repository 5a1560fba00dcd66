//! The entity tree of a quadzen recording (documented in `docs/viewer.md`). Every logger goes
//! through these functions so the scheme is written down once. `scene` is the trajectory (or
//! scenario) name, `run` the condition or policy flown on it.

/// Static: the world's axes convention (z up).
pub const WORLD: &str = "world";

/// Static: the whole reference path of a scene, drawn once.
pub fn reference_path(scene: &str) -> String {
    format!("world/{scene}/reference/path")
}

/// The current reference point of a scene.
pub fn reference_point(scene: &str) -> String {
    format!("world/{scene}/reference/point")
}

/// The vehicle's pose (Transform3D); its model (`body`, `arms`, `rotors`, `axes`) sits below.
pub fn vehicle(scene: &str, run: &str) -> String {
    format!("world/{scene}/{run}/vehicle")
}

/// The flown path.
pub fn trail(scene: &str, run: &str) -> String {
    format!("world/{scene}/{run}/trail")
}

/// An arrow (`thrust`, `velocity`, `drag`), world frame, from the vehicle's position.
pub fn arrow(scene: &str, run: &str, name: &str) -> String {
    format!("world/{scene}/{run}/arrows/{name}")
}

/// The plots of one kind (`error`, `thrust`, `rates`, `rotors`, `reward`) of a scene.
pub fn plot_group(scene: &str, group: &str) -> String {
    format!("plots/{scene}/{group}")
}

/// One time series.
pub fn series(scene: &str, group: &str, run: &str, name: &str) -> String {
    format!("plots/{scene}/{group}/{run}/{name}")
}
