//! Closed-loop checks on the realistic plant (issue: simulation core §7) and the scenario
//! files themselves.

mod common;

use common::{load, ramp_windows, scenarios_dir};
use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::{control::DragCoefficients, fly, scenario::Scenario};

fn e_a(mut s: Scenario, variant: ControllerVariant, drag: Option<DragCoefficients>) -> f64 {
    s.set_controller(variant, drag);
    let report = fly(&s, |_, _| {});
    assert_eq!(report.crash, None, "{} with {variant:?} crashed", s.name());
    report.tracking.rmse
}

/// E_a of the drag-unaware and the drag-aware (circle-identified) controller on `name`.
fn unaware_and_aware(name: &str) -> (f64, f64) {
    let s = load(name);
    let no_drag = e_a(s.clone(), ControllerVariant::NoDrag, None);
    let aware = e_a(s, ControllerVariant::DragAware, Some(DragCoefficients::CIRCLE_ID));
    eprintln!(
        "{name}: E_a drag-unaware {:.3} cm, drag-aware {:.3} cm, ratio {:.4}",
        100.0 * no_drag,
        100.0 * aware,
        aware / no_drag
    );
    (no_drag, aware)
}

/// Asserts that `ratio` lies within a factor `MARGIN` of `measured`, either way.
fn assert_ratio_near(name: &str, ratio: f64, measured: f64) {
    assert!(
        ratio <= MARGIN * measured && ratio >= measured / MARGIN,
        "{name}: drag-aware / drag-unaware E_a = {ratio:.4}, measured {measured} (allowed a factor {MARGIN} either way)"
    );
}

/// How far the E_a ratios may move from their measured values before a test says so: a factor
/// 2 either way. Re-measure (the tests print the values) when the plant or the controller is
/// meant to change.
const MARGIN: f64 = 2.0;

/// Without drag compensation the realistic plant's E_a is the paper's, P Table I: 17.53 cm on
/// the circle and 11.27 cm on the lemniscate (measured 16.78 and 10.72 cm). The error is the
/// unmodelled drag, about D v / k_p, which the realistic plant's D reproduces; 20 % is allowed.
#[test]
fn drag_unaware_error_is_within_20_percent_of_table_i() {
    for (name, paper) in [("circle", 0.1753), ("lemniscate", 0.1127)] {
        let (no_drag, _) = unaware_and_aware(name);
        assert!((no_drag - paper).abs() <= 0.2 * paper, "{name}: drag-unaware E_a {no_drag:.4} m, P Table I {paper} m");
    }
}

/// P §VII-D, Table I: drag compensation cuts E_a on the circle (17.53 to 6.54 cm in the paper,
/// a ratio of 0.37). On the realistic plant the circle-identified coefficients are nearly exact
/// at the circle's thrust (docs/plant.md), and no noise or latency is on, so the cut is far
/// deeper: measured 16.78 to 0.180 cm, a ratio of 0.0107.
#[test]
fn drag_compensation_cuts_circle_error_about_ninetyfold() {
    let (no_drag, aware) = unaware_and_aware("circle");
    assert_ratio_near("circle", aware / no_drag, 0.0107);
}

/// P §VII-D, Table I: on the lemniscate the circle-identified coefficients cut E_a from 11.27
/// to 5.56 cm in the paper (0.49). Here: measured 10.72 to 1.96 cm, a ratio of 0.183; the
/// lemniscate's thrust, and so the rotor-speed drag, varies along the path, which the constant
/// coefficients cannot follow.
#[test]
fn drag_compensation_cuts_lemniscate_error_about_fivefold() {
    let (no_drag, aware) = unaware_and_aware("lemniscate");
    assert_ratio_near("lemniscate", aware / no_drag, 0.183);
}

/// The drag-unaware and drag-aware (circle-identified) windows of ramp `name`, printed in cm.
fn ramp_pair(name: &str) -> (Vec<f64>, Vec<f64>) {
    let no_drag = ramp_windows(name, ControllerVariant::NoDrag, None);
    let aware = ramp_windows(name, ControllerVariant::DragAware, Some(DragCoefficients::CIRCLE_ID));
    let cm = |x: &[f64]| x.iter().map(|e| format!("{:.2}", 100.0 * e)).collect::<Vec<_>>().join(" ");
    eprintln!("{name} per 0.5 m/s of ramp speed, cm:\n  drag-unaware {}\n  drag-aware   {}", cm(&no_drag), cm(&aware));
    (no_drag, aware)
}

/// P Fig. 6–7 find that compensation "does not improve trajectory tracking for small speeds
/// below 0.5 m/s". On this plant (no noise, no latency) the unmodelled drag, about
/// d v / k_p, is still the largest error there, so compensation removes most of it in relative
/// terms: measured, per bin of reference speed (as `quadzen eval` bins it), 0.82 to 0.17 cm on
/// the circle and 1.01 to 0.17 cm on the lemniscate, ratios of 0.21 and 0.17. Where the
/// simulation and the paper agree is the size of the gain: about a centimetre, too small to
/// show beside the errors of real flights (the compensated E_a of P Table I are 5.5 to 8.2
/// cm). So: the unaware error is under 1.2 cm (the gain can be no larger), and the ratio is
/// within a factor `MARGIN` of 0.21.
fn assert_below_half_a_metre_per_second(name: &str) {
    let (no_drag, aware) = ramp_pair(name);
    let (no_drag, aware) = (no_drag[0], aware[0]);
    assert!(no_drag < 0.012, "{name} below 0.5 m/s: drag-unaware RMS {no_drag:.4} m, want under 1.2 cm");
    assert_ratio_near(&format!("{name} below 0.5 m/s"), aware / no_drag, 0.21);
}

#[test]
fn circle_ramp_below_half_a_metre_per_second_error_is_sub_centimetre_and_compensation_cuts_it_fivefold() {
    assert_below_half_a_metre_per_second("circle_ramp");
}

#[test]
fn lemniscate_ramp_below_half_a_metre_per_second_error_is_sub_centimetre_and_compensation_cuts_it_fivefold() {
    assert_below_half_a_metre_per_second("lemniscate_ramp");
}

/// P Fig. 6–7: above 0.5 m/s compensation "noticeably" improves tracking, more so as the speed
/// grows. Asserted: in every window above 0.5 m/s the drag-aware error is under half the
/// drag-unaware one (measured at most 0.16 on the circle, 0.25 on the lemniscate), and the
/// gain in the last window (4.5–5 m/s) is at least ten times the gain below 0.5 m/s (measured
/// 18.3 against 0.65 cm on the circle, 28 times; 8.6 against 0.44 cm on the lemniscate, 20
/// times).
fn assert_gain_grows_with_speed(name: &str) {
    let (no_drag, aware) = ramp_pair(name);
    for (i, (u, a)) in no_drag.iter().zip(&aware).enumerate().skip(1) {
        assert!(a < &(0.5 * u), "{name}, window {i}: drag-aware {a:.4} m against drag-unaware {u:.4} m");
    }
    let gain = |i: usize| no_drag[i] - aware[i];
    let last = no_drag.len() - 1;
    assert!(
        gain(last) >= 10.0 * gain(0),
        "{name}: gain {:.4} m at the top against {:.4} m below 0.5 m/s",
        gain(last),
        gain(0)
    );
}

#[test]
fn circle_ramp_compensation_gain_grows_with_speed() {
    assert_gain_grows_with_speed("circle_ramp");
}

#[test]
fn lemniscate_ramp_compensation_gain_grows_with_speed() {
    assert_gain_grows_with_speed("lemniscate_ramp");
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
