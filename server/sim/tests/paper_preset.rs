//! The paper preset (`docs/plant.md#the-paper-preset`) against P Table I and Figs. 6–7, and the
//! controller's latency compensation it flies with.
//!
//! The preset has one parameter fitted on the circle rows of Table I (the thrust error); the
//! lemniscate rows and the ramps are checks it was not tuned on. `--nocapture` prints the
//! measured values.

mod common;

use common::{load, ramp_windows};
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::{ControllerVariant, Scenario};

/// The three conditions of P Table I: no drag compensation, circle- and lemniscate-identified
/// coefficients (P §VII-C).
const CONDITIONS: [(ControllerVariant, DragCoefficients); 3] = [
    (ControllerVariant::NoDrag, DragCoefficients::NONE),
    (ControllerVariant::DragAware, DragCoefficients::CIRCLE_ID),
    (ControllerVariant::DragAware, DragCoefficients::LEMNISCATE_ID),
];

/// (max |E_p|, std |E_p|, E_a) in m of the three conditions on `name`.
fn table_row(name: &str) -> [[f64; 3]; 3] {
    let base = load(name);
    CONDITIONS.map(|(variant, drag)| {
        let mut s = base.clone();
        s.set_controller(variant, Some(drag));
        let report = quadzen_sim::fly(&s, |_, _| {});
        assert_eq!(report.crash, None, "{name} with {variant:?} {drag:?} crashed");
        let t = report.tracking;
        [t.max, t.std, t.rmse]
    })
}

/// P Table I, in m: per condition (no drag, circle-identified, lemniscate-identified),
/// (max |E_p|, std |E_p|, E_a).
const PAPER_CIRCLE: [[f64; 3]; 3] = [[0.2108, 0.0211, 0.1753], [0.1454, 0.0263, 0.0654], [0.1239, 0.0253, 0.0816]];
const PAPER_LEMNISCATE: [[f64; 3]; 3] = [[0.1679, 0.0319, 0.1127], [0.1025, 0.0230, 0.0556], [0.1002, 0.0223, 0.0551]];

/// How far a cell may be from the paper's: the target of 30 %.
const TOLERANCE: f64 = 0.30;

/// All six cells of P Table I within 30 % of the paper's in max |E_p|, std |E_p| and E_a, and
/// compensation beats none on both trajectories. Fitted on the circle row
/// (docs/plant.md#the-paper-preset); the lemniscate row is a check. `--nocapture` prints the
/// measured values (docs/plant.md has them).
///
/// Catches: a floor of the wrong shape (before: a constant thrust bias, std 0.17 cm against
/// the paper's 2.63 on the compensated circle), or of the wrong size.
#[test]
fn paper_preset_table_i_cells_are_within_30_percent_in_max_std_and_e_a() {
    let stat = ["max", "std", "E_a"];
    for (name, paper) in [("paper_circle", PAPER_CIRCLE), ("paper_lemniscate", PAPER_LEMNISCATE)] {
        let row = table_row(name);
        for (k, (cell, want)) in row.iter().zip(&paper).enumerate() {
            eprintln!(
                "{name}, condition {k}: max {:.2} std {:.2} E_a {:.2} cm (paper {:.2} {:.2} {:.2})",
                100.0 * cell[0],
                100.0 * cell[1],
                100.0 * cell[2],
                100.0 * want[0],
                100.0 * want[1],
                100.0 * want[2]
            );
        }
        for (k, (cell, want)) in row.iter().zip(&paper).enumerate() {
            for i in 0..3 {
                let ratio = cell[i] / want[i];
                assert!(
                    (ratio - 1.0).abs() <= TOLERANCE,
                    "{name}, condition {k}: {} {:.4} m against P Table I {} m (ratio {ratio:.2})",
                    stat[i],
                    cell[i],
                    want[i]
                );
            }
        }
        let e_a = row.map(|c| c[2]);
        assert!(e_a[1] < e_a[0] && e_a[2] < e_a[0], "{name}: compensation must beat none: {e_a:?}");
    }
}

/// P Figs. 6–7: compensation "does not improve trajectory tracking for small speeds below
/// 0.5 m/s but noticeably does so for higher speeds". On the paper preset, binned by reference
/// speed as `quadzen eval` bins it, below 0.5 m/s the circle-identified coefficients change
/// the error by under 20 % (the error floor dominates there), and in the last bin
/// (4.5–5 m/s) they cut it by more than a third. Measured values in
/// docs/plant.md#the-paper-preset. Neither ramp was used in the fit.
#[test]
fn paper_preset_ramps_gain_nothing_below_half_a_metre_per_second_and_much_at_the_top() {
    for name in ["paper_circle_ramp", "paper_lemniscate_ramp"] {
        let no_drag = ramp_windows(name, ControllerVariant::NoDrag, None);
        let aware = ramp_windows(name, ControllerVariant::DragAware, Some(DragCoefficients::CIRCLE_ID));
        let cm = |x: &[f64]| x.iter().map(|e| format!("{:.2}", 100.0 * e)).collect::<Vec<_>>().join(" ");
        eprintln!("{name} per 0.5 m/s, cm:\n  drag-unaware {}\n  drag-aware   {}", cm(&no_drag), cm(&aware));
        let low = aware[0] / no_drag[0];
        assert!((low - 1.0).abs() < 0.2, "{name} below 0.5 m/s: drag-aware / drag-unaware {low:.3}");
        let top = aware[9] / no_drag[9];
        assert!(top < 2.0 / 3.0, "{name} at 4.5-5 m/s: drag-aware / drag-unaware {top:.3}");
    }
}

/// The paper circle with a command latency of 54.5 ms (62 ms in all with the estimate's delay
/// and age), and the controller compensating `compensation` s.
fn slow_pipeline_circle(compensation: f64) -> Scenario {
    let text = common::text("paper_circle");
    let text = text.replacen("preset = \"paper\"", "preset = \"paper\"\nlatency = 0.0545", 1);
    let text = text.replacen("latency_compensation = 0.032", &format!("latency_compensation = {compensation}"), 1);
    assert!(text.contains(&format!("latency_compensation = {compensation}")));
    Scenario::from_toml(&text, "slow paper_circle").unwrap_or_else(|e| panic!("{e}"))
}

/// Latency compensation by prediction keeps a slow pipeline flying: with 62 ms of latency the
/// uncompensated controller loses the circle (the feedback loop goes unstable; the crash limit
/// of 2 m ends the flight), while compensating 32 ms, the paper's figure, or the whole 62 ms
/// flies it (measured E_a 7.19 and 7.14 cm, circle-identified). At the paper preset's own 32 ms
/// compensation matters little for E_a (measured 6.64 cm with it, 6.71 cm without): its
/// error floor is not the latency (docs/plant.md#the-paper-preset).
///
/// Catches: a predictor that does not predict, or predicts the wrong way.
#[test]
fn latency_compensation_keeps_a_62_ms_pipeline_flying() {
    let fly = |s: &Scenario| quadzen_sim::fly(s, |_, _| {});
    assert!(fly(&slow_pipeline_circle(0.0)).crash.is_some(), "uncompensated 62 ms should lose the circle");
    for compensation in [0.032, 0.062] {
        let r = fly(&slow_pipeline_circle(compensation));
        eprintln!("62 ms pipeline, {compensation} s compensated: E_a {:.2} cm", 100.0 * r.tracking.rmse);
        assert_eq!(r.crash, None, "compensating {compensation} s");
        assert!(r.tracking.rmse < 0.1, "compensating {compensation} s: E_a {:.4} m", r.tracking.rmse);
    }
}
