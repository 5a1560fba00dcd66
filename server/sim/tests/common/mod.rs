//! What several integration tests need: the shipped scenario files, and the error of the
//! paper's speed ramps by reference speed (P Figs. 6–7).

#![allow(dead_code)] // each test binary uses its own part

use std::path::PathBuf;

use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::{ControllerVariant, Scenario};
use quadzen_sim::{SPEED_BIN_WIDTH, SpeedBins, fly};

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

/// The ramps of P Fig. 6–7: maximum speed 0 to 5 m/s in 30 s.
pub const RAMP_MAX_SPEED: f64 = 5.0;

/// RMS |E_p| of a flight of ramp `name` per bin of reference speed, m: bin i holds the control
/// cycles whose reference speed |v_ref| lies in [0.5 i, 0.5 (i + 1)) m/s, the binning of
/// `quadzen eval` and `quadzen fly` (`SpeedBins`) and of P Figs. 6–7, which plot the error
/// against the reference speed. Bin 0 is below 0.5 m/s; ten bins up to the ramp's 5 m/s.
pub fn ramp_windows(name: &str, variant: ControllerVariant, drag: Option<DragCoefficients>) -> Vec<f64> {
    let mut s = load(name);
    s.set_controller(variant, drag);
    let mut bins = SpeedBins::default();
    let report = fly(&s, |rec, measured| {
        if measured {
            bins.push(rec.v_ref.norm(), rec.e_p);
        }
    });
    assert_eq!(report.crash, None, "{name} with {variant:?} crashed");
    let n = (RAMP_MAX_SPEED / SPEED_BIN_WIDTH).round() as usize;
    let counts: Vec<u64> = (0..n).map(|i| bins.samples(i)).collect();
    assert!(counts.iter().all(|&k| k >= 10), "{name}: too few samples per speed bin: {counts:?}");
    (0..n).map(|i| bins.rms(i).unwrap_or(f64::NAN)).collect()
}
