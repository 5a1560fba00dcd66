//! Closed-loop checks on the realistic plant (issue: simulation core §7) and the scenario
//! files themselves.

use std::path::PathBuf;

use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::{control::DragCoefficients, fly, scenario::Scenario};

fn scenarios_dir() -> PathBuf {
    // At run time: cargo sets it for the test, while the value compiled in may name another
    // checkout whose build this binary is (CI's clone shares the target dir).
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
        .join("../../scenarios")
}

fn load(name: &str) -> Scenario {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Scenario::from_toml(&text, &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"))
}

fn e_a(mut s: Scenario, variant: ControllerVariant, drag: Option<DragCoefficients>) -> f64 {
    s.set_controller(variant, drag);
    let report = fly(&s, |_, _| {});
    assert_eq!(report.crash, None, "{} with {variant:?} crashed", s.name());
    report.tracking.rmse
}

/// The paper's headline (P §VII-D, Table I): drag compensation roughly halves E_a. Here the
/// drag-aware controller with the circle-identified coefficients must reach at most 0.6 times
/// the drag-unaware E_a.
fn assert_headline(name: &str) {
    let s = load(name);
    let no_drag = e_a(s.clone(), ControllerVariant::NoDrag, None);
    let aware = e_a(s, ControllerVariant::DragAware, Some(DragCoefficients::CIRCLE_ID));
    assert!(aware <= 0.6 * no_drag, "{name}: drag-aware E_a {aware:.4} m vs drag-unaware {no_drag:.4} m");
}

#[test]
fn drag_compensation_cuts_circle_error_by_at_least_40_percent() {
    assert_headline("circle");
}

#[test]
fn drag_compensation_cuts_lemniscate_error_by_at_least_40_percent() {
    assert_headline("lemniscate");
}

/// P Fig. 6–7: below 0.5 m/s drag compensation makes no difference: the two controllers are
/// within 10 % of each other, or both under 1 cm. The paper ramps the trajectory's *maximum*
/// speed linearly (0 to 5 m/s in 30 s), so "below 0.5 m/s" is the first 3 s of the ramp; on the
/// circle this is also where the instantaneous speed is below 0.5 m/s.
/// Time at which the ramp (0 to 5 m/s in 30 s) passes 0.5 m/s.
const RAMP_BELOW_HALF_MPS: f64 = 0.5 / 5.0 * 30.0;

fn assert_slow_part_of_ramp_is_unaffected(name: &str) {
    let s = load(name);
    let slow_rms = |variant, drag| {
        let mut s = s.clone();
        s.set_controller(variant, drag);
        let (mut sum, mut n) = (0.0, 0);
        let report = fly(&s, |rec, measured| {
            if measured && rec.t < RAMP_BELOW_HALF_MPS {
                sum += rec.e_p * rec.e_p;
                n += 1;
            }
        });
        assert_eq!(report.crash, None);
        assert!(n > 50, "too few slow samples: {n}");
        (sum / n as f64).sqrt()
    };
    let no_drag = slow_rms(ControllerVariant::NoDrag, None);
    let aware = slow_rms(ControllerVariant::DragAware, Some(DragCoefficients::CIRCLE_ID));
    eprintln!("{name} below 0.5 m/s: drag-aware {aware:.5} m, drag-unaware {no_drag:.5} m");
    let close = (aware - no_drag).abs() <= 0.1 * no_drag.max(aware);
    assert!(close || (aware < 0.01 && no_drag < 0.01), "{name} below 0.5 m/s: {aware:.4} m vs {no_drag:.4} m");
}

#[test]
fn circle_ramp_below_half_a_metre_per_second_is_unaffected_by_drag_compensation() {
    assert_slow_part_of_ramp_is_unaffected("circle_ramp");
}

#[test]
fn lemniscate_ramp_below_half_a_metre_per_second_is_unaffected_by_drag_compensation() {
    assert_slow_part_of_ramp_is_unaffected("lemniscate_ramp");
}

#[test]
fn every_scenario_file_parses_flies_to_the_end_and_does_not_crash() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(scenarios_dir()).expect("scenarios/ exists") {
        let path = entry.expect("readable entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            names.push(path.file_stem().expect("file name").to_string_lossy().into_owned());
        }
    }
    assert!(names.len() >= 6, "expected at least six scenarios, found {names:?}");
    for name in names {
        let s = load(&name);
        let report = fly(&s, |_, _| {});
        assert_eq!(report.crash, None, "{name} crashed");
        assert_eq!(report.steps, s.total_steps(), "{name} stopped early");
        assert!(report.tracking.rmse.is_finite() && report.tracking.rmse < 0.5, "{name}: E_a {}", report.tracking.rmse);
    }
}

#[test]
fn same_scenario_and_seed_fly_identically() {
    let s = load("train_random");
    let mut a = Vec::new();
    let mut b = Vec::new();
    fly(&s, |r, _| a.push(r.p));
    fly(&s, |r, _| b.push(r.p));
    assert_eq!(a, b);
}
