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

/// E_a (m) of the three conditions on `name`.
fn table_row(name: &str) -> [f64; 3] {
    let base = load(name);
    CONDITIONS.map(|(variant, drag)| {
        let mut s = base.clone();
        s.set_controller(variant, Some(drag));
        let report = quadzen_sim::fly(&s, |_, _| {});
        assert_eq!(report.crash, None, "{name} with {variant:?} {drag:?} crashed");
        report.tracking.rmse
    })
}

/// P Table I, E_a in m: (no drag, circle-identified, lemniscate-identified).
const PAPER_CIRCLE: [f64; 3] = [0.1753, 0.0654, 0.0816];
const PAPER_LEMNISCATE: [f64; 3] = [0.1127, 0.0556, 0.0551];

/// How far a cell may be from the paper's: the target of 30 %.
const TOLERANCE: f64 = 0.30;

/// All six E_a cells of P Table I within 30 % of the paper's, and the orderings the paper
/// found: on each trajectory, compensation beats none, and the coefficients identified on that
/// trajectory beat the other ones (on the lemniscate the paper's margin is 1 %: 5.51 against
/// 5.56 cm). Fitted on the circle row (docs/plant.md#the-paper-preset), measured 18.24, 6.64,
/// 7.32 cm there; the lemniscate row is a check: measured 11.61, 5.77, 5.18 cm.
#[test]
fn paper_preset_table_i_cells_are_within_30_percent_and_keep_the_papers_ordering() {
    for (name, paper) in [("paper_circle", PAPER_CIRCLE), ("paper_lemniscate", PAPER_LEMNISCATE)] {
        let e = table_row(name);
        eprintln!(
            "{name}: E_a no-drag {:.2} cm, circle-id {:.2} cm, lemniscate-id {:.2} cm (paper {:.2}, {:.2}, {:.2})",
            100.0 * e[0],
            100.0 * e[1],
            100.0 * e[2],
            100.0 * paper[0],
            100.0 * paper[1],
            100.0 * paper[2]
        );
        for (k, (got, want)) in e.iter().zip(paper).enumerate() {
            assert!(
                (got / want - 1.0).abs() <= TOLERANCE,
                "{name}, condition {k}: E_a {got:.4} m against P Table I {want} m"
            );
        }
        assert!(e[1] < e[0] && e[2] < e[0], "{name}: compensation must beat none: {e:?}");
        let own_best = if name == "paper_circle" { e[1] < e[2] } else { e[2] < e[1] };
        assert!(own_best, "{name}: the coefficients identified on this trajectory must be best: {e:?}");
    }
}

/// P Figs. 6–7: compensation "does not improve trajectory tracking for small speeds below
/// 0.5 m/s but noticeably does so for higher speeds". On the paper preset, below 0.5 m/s the
/// circle-identified coefficients change the error by under 20 % (measured 3 % on the circle,
/// 2 % on the lemniscate: the floor of noise, delay and thrust error dominates there), and in
/// the last window (4.5–5 m/s) they cut it by more than a third (measured 7.8 against 22.4 cm
/// on the circle, 6.2 against 12.9 cm on the lemniscate). Neither ramp was used in the fit.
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
