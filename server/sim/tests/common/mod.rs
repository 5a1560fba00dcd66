//! What several integration tests need: the shipped scenario files, and the windows of the
//! paper's speed ramps (P Figs. 6–7).

#![allow(dead_code)] // each test binary uses its own part

use std::path::PathBuf;

use quadzen_sim::control::DragCoefficients;
use quadzen_sim::fly;
use quadzen_sim::scenario::{ControllerVariant, Scenario};

/// `scenarios/` of this checkout, found at run time: cargo sets the variable for the test,
/// while the value compiled in may name another checkout whose build this binary is (CI's
/// clone shares the target dir).
pub fn scenarios_dir() -> PathBuf {
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
        .join("../../scenarios")
}

/// The text of `scenarios/<name>.toml`.
pub fn text(name: &str) -> String {
    let path = scenarios_dir().join(format!("{name}.toml"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `scenarios/<name>.toml`, parsed.
pub fn load(name: &str) -> Scenario {
    let path = scenarios_dir().join(format!("{name}.toml"));
    Scenario::from_toml(&text(name), &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"))
}

/// Width of the ramp windows, m/s of the ramp's maximum speed.
pub const RAMP_WINDOW_MPS: f64 = 0.5;
/// The ramps of P Fig. 6–7: maximum speed 0 to 5 m/s in 30 s.
pub const RAMP_MAX_SPEED: f64 = 5.0;
pub const RAMP_DURATION: f64 = 30.0;

/// RMS |E_p| of a flight of ramp `name` in windows of 0.5 m/s of the ramp's maximum speed (3 s
/// each; on the circle this is the speed itself), m: window 0 is below 0.5 m/s.
pub fn ramp_windows(name: &str, variant: ControllerVariant, drag: Option<DragCoefficients>) -> Vec<f64> {
    let mut s = load(name);
    s.set_controller(variant, drag);
    let windows = (RAMP_MAX_SPEED / RAMP_WINDOW_MPS).round() as usize;
    let (mut sum_sq, mut n) = (vec![0.0; windows], vec![0usize; windows]);
    let report = fly(&s, |rec, measured| {
        let i = ((rec.t / RAMP_DURATION * RAMP_MAX_SPEED / RAMP_WINDOW_MPS) as usize).min(windows - 1);
        if measured {
            sum_sq[i] += rec.e_p * rec.e_p;
            n[i] += 1;
        }
    });
    assert_eq!(report.crash, None, "{name} with {variant:?} crashed");
    assert!(n.iter().all(|&k| k > 100), "{name}: too few samples per window: {n:?}");
    sum_sq.iter().zip(&n).map(|(s, &k)| (s / k as f64).sqrt()).collect()
}
