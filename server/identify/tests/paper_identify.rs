//! The paper's identification (P §VII-C) on the paper preset (docs/plant.md#the-paper-preset,
//! docs/identification.md#the-paper-preset): (d_x, d_y) from zero with d_z = 0 and
//! k_h = 0.009 held, two measured loops after one warm-up loop, as the paper did. The preset
//! was calibrated on the circle rows of P Table I, not on these identifications.
//! `--nocapture` prints the measured values; `cargo run --release -p quadzen-identify
//! --example paper_identify` prints them with d_z free as well.

use std::path::PathBuf;

use quadzen_identify::{Coefficient, IdentifyConfig, IdentifyOutcome, identify};
use quadzen_sim::scenario::{ControllerVariant, Scenario};

fn load(name: &str) -> Scenario {
    let dir =
        PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()));
    let path = dir.join(format!("../../scenarios/{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Scenario::from_toml(&text, &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"))
}

/// `params` identified on `name` from (0, 0, 0, 0.009).
fn identified(name: &str, params: Vec<Coefficient>) -> IdentifyOutcome {
    let mut config = IdentifyConfig::new(load(name)).with_params(params);
    config.set_start(&[0.0, 0.0, 0.0, 0.009]).unwrap_or_else(|e| panic!("{e}"));
    identify(&config, |_| {}).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// How far an identified coefficient may be from the paper's: the 15 %.
const TOLERANCE: f64 = 0.15;

/// On both trajectories, d_x and d_y within 15 % of the paper's identified values: circle
/// (0.544, 0.386), lemniscate (0.491, 0.236) 1/s (P §VII-C); and on the circle at 2.8 m/s,
/// (0.425, 0.256), the identification the preset's split of the drag was set from.
///
/// Catches: a paper plant whose error floor is absorbed into the drag coefficients (before
/// this preset: lemniscate d_y 0.311, +32 %), or whose drag does not depend on the speed as
/// the paper's identifications say (the lemniscate's lower coefficients).
#[test]
fn paper_preset_identification_gives_the_papers_coefficients_within_15_percent() {
    for (name, paper) in
        [("paper_circle", [0.544, 0.386]), ("paper_lemniscate", [0.491, 0.236]), ("paper_circle_2p8", [0.425, 0.256])]
    {
        let out = identified(name, vec![Coefficient::Dx, Coefficient::Dy]);
        let d = out.coefficients;
        eprintln!(
            "{name}: d_x {:.4} d_y {:.4} (paper {} {}), E_a {:.2} -> {:.2} cm in {} iterations",
            d.dx,
            d.dy,
            paper[0],
            paper[1],
            100.0 * out.start_cost,
            100.0 * out.cost,
            out.iterations
        );
        for (got, want, what) in [(d.dx, paper[0], "d_x"), (d.dy, paper[1], "d_y")] {
            assert!((got / want - 1.0).abs() <= TOLERANCE, "{name}: {what} {got:.4} against the paper's {want}");
        }
    }
}

/// P §VII-C found that "a non zero drag coefficient in the z-direction d_z does not improve the
/// trajectory tracking performance". With d_z free as well, the identified set must leave at
/// least half of the circle's error floor over the scenario's ten loops: measured 6.31 cm with
/// d_z = 0 and 3.71 cm with d_z = -0.70 free (docs/identification.md#the-paper-preset).
///
/// Catches: a floor that is a constant thrust bias, which d_z, acting through z_B^T v, constant
/// on the circle, cancels (before this preset: 6.52 to 1.51 cm, with d_z = -1.42).
#[test]
fn paper_preset_floor_is_not_a_thrust_bias_that_a_free_d_z_removes() {
    let s = load("paper_circle");
    let ten_loops = |d| {
        let mut s = s.clone();
        s.set_controller(ControllerVariant::DragAware, Some(d));
        quadzen_sim::fly(&s, |_, _| {}).e_a().unwrap_or(f64::INFINITY)
    };
    let fixed = identified("paper_circle", vec![Coefficient::Dx, Coefficient::Dy]).coefficients;
    let free = identified("paper_circle", vec![Coefficient::Dx, Coefficient::Dy, Coefficient::Dz]).coefficients;
    let (e_fixed, e_free) = (ten_loops(fixed), ten_loops(free));
    eprintln!(
        "paper_circle, ten loops: E_a {:.2} cm with d_z = 0, {:.2} cm with d_z = {:.3} free",
        100.0 * e_fixed,
        100.0 * e_free,
        free.dz
    );
    assert!(
        e_free >= 0.5 * e_fixed,
        "a free d_z ({:.3}) removes the floor: E_a {e_free:.4} m against {e_fixed:.4} m",
        free.dz
    );
}
