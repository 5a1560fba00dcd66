//! The controller's latency compensation (`control/predictor.rs`,
//! docs/plant.md#latency-compensation): its prediction against closed forms of the
//! controller's own model, and compensation matched to the latency against none on both
//! presets and both of the paper's paths.

mod common;

use quadzen_sim::control::{DragCoefficients, Estimate, Predictor, RateCommand, Response};
use quadzen_sim::frames::{GRAVITY, Quat, Vec3};
use quadzen_sim::plant::PlantParams;
use quadzen_sim::scenario::{ControllerVariant, Scenario};

const TAU: f64 = 0.032;

fn hover() -> RateCommand {
    RateCommand { c_cmd: GRAVITY, w_des: Vec3::zeros(), w_dot_des: Vec3::zeros() }
}

fn level(v: Vec3) -> Estimate {
    Estimate { p: Vec3::new(1.0, 2.0, 3.0), v, q: Quat::identity(), w: Vec3::zeros() }
}

/// A predictor over `TAU` for the realistic plant's response, hovering since t = 0.
fn predictor(drag: DragCoefficients) -> Predictor {
    let mut p = Predictor::new(TAU, &drag, Response::of(&PlantParams::realistic()));
    p.reset(0.0, hover());
    p
}

fn assert_rel(got: f64, want: f64, tol: f64, what: &str) {
    assert!((got - want).abs() <= tol * want.abs(), "{what}: {got:.9e}, want {want:.9e}");
}

/// The response is the scenario's: the motors' time constant, and per axis the rate loop's
/// (1 + K_d) / K_p, 43 ms in roll and pitch and 100 ms in yaw with the default gains; the
/// ideal plant has neither motors nor K_d.
///
/// Catches: fixed time constants, or the yaw axis given the roll one.
#[test]
fn the_response_is_the_scenarios_motors_and_rate_loop() {
    let r = Response::of(&PlantParams::realistic());
    assert_eq!(r.thrust_time_constant, 0.033);
    let want = Vec3::new(30.0 / 1.3, 30.0 / 1.3, 10.0);
    assert!((r.rate_bandwidth - want).norm() < 1e-12, "{:?}", r.rate_bandwidth);
    let mut slow = PlantParams::realistic();
    slow.vehicle.motor_time_constant = 0.05;
    slow.rate_loop.kp = [20.0, 25.0, 4.0];
    slow.rate_loop.kd = [0.5, 0.25, 1.0];
    let r = Response::of(&slow);
    assert_eq!(r.thrust_time_constant, 0.05);
    assert!((r.rate_bandwidth - Vec3::new(20.0 / 1.5, 20.0, 2.0)).norm() < 1e-12, "{:?}", r.rate_bandwidth);
    let r = Response::of(&PlantParams::ideal());
    assert_eq!(r.thrust_time_constant, 0.0);
    assert!((r.rate_bandwidth - Vec3::new(30.0, 30.0, 10.0)).norm() < 1e-12);
}

/// Level hover at constant velocity: without drag the position moves by v tau and nothing
/// else changes; with the controller's D the velocity decays as v e^(-d tau) per axis, P (2);
/// with k_h the thrust grows by k_h v_h^2, P (5), v_h = v^T (x_B + y_B), and lifts the vehicle.
///
/// Catches: the drag or the k_h term left out of the prediction, or either's sign flipped.
#[test]
fn prediction_carries_the_controllers_drag_and_k_h() {
    let v0 = Vec3::new(3.0, -2.0, 0.0);
    let est = level(v0);
    let got = predictor(DragCoefficients::NONE).predict(&est, 1.0);
    assert!((got.p - (est.p + v0 * TAU)).norm() < 1e-12, "{:?}", got.p);
    assert!((got.v - v0).norm() < 1e-12 && got.q.angle() < 1e-12, "{got:?}");

    let d = DragCoefficients { dx: 0.544, dy: 0.386, dz: 0.0, kh: 0.0 };
    let got = predictor(d).predict(&est, 1.0);
    assert_rel(got.v.x, v0.x * (-d.dx * TAU).exp(), 1e-9, "v_x under d_x");
    assert_rel(got.v.y, v0.y * (-d.dy * TAU).exp(), 1e-9, "v_y under d_y");
    assert_rel(got.p.x - est.p.x, v0.x * (1.0 - (-d.dx * TAU).exp()) / d.dx, 1e-9, "p_x under d_x");

    let kh = DragCoefficients { kh: 0.009, ..DragCoefficients::NONE };
    let got = predictor(kh).predict(&est, 1.0);
    let v_h = v0.x + v0.y;
    assert_rel(got.v.z, kh.kh * v_h * v_h * TAU, 1e-9, "v_z from k_h");
}

/// A command's thrust builds up through the motors: a step of 5 m/s^2 that took effect 10 ms
/// before the prediction starts has reached 5 (1 - e^(-10 ms / tau_m)) there, and the predicted
/// climb is the integral of the lagged step, 5 (tau - tau_m e^(-10 ms / tau_m) (1 - e^(-tau /
/// tau_m))), not 5 tau.
///
/// Catches: the prediction starting the thrust at the command, or a lost motor lag.
#[test]
fn prediction_starts_from_the_thrust_built_up_so_far() {
    let mut p = predictor(DragCoefficients::NONE);
    let step = RateCommand { c_cmd: GRAVITY + 5.0, ..hover() };
    p.send(0.0, step);
    let t = TAU + 0.010;
    let got = p.predict(&level(Vec3::zeros()), t);
    let tm: f64 = 0.033;
    let want = 5.0 * (TAU - tm * (-0.010 / tm).exp() * (1.0 - (-TAU / tm).exp()));
    assert_rel(got.v.z, want, 1e-9, "climb rate after the step");
    // Asking again at the same time predicts the same: the thrust is not run on twice.
    let again = p.predict(&level(Vec3::zeros()), t);
    assert_eq!(again.v.z, got.v.z);
}

/// A rate command sent half the horizon ago acts over the horizon's second half, s = 16 ms,
/// with each axis's own bandwidth a: the rate is w (1 - e^(-a s)) and the angle its integral,
/// w (s - (1 - e^(-a s)) / a). A w'_des of the command drives the rate on as the rate loop's
/// feed-forward does: w'_des (s - (1 - e^(-a s)) / a) / a more.
///
/// Catches: commands applied at their send time, one time constant for all axes, or the
/// w'_des feed-forward left out.
#[test]
fn rates_follow_each_axis_own_response() {
    let response = Response::of(&PlantParams::realistic());
    let s = 0.5 * TAU;
    let t = 1.0;
    for axis in 0..3 {
        let a = response.rate_bandwidth[axis];
        let integral = s - (1.0 - (-a * s).exp()) / a;
        for (w_des, w_dot_des, want) in [(1.0, 0.0, integral), (0.0, 20.0, 20.0 * integral / a)] {
            let mut p = predictor(DragCoefficients::NONE);
            let mut cmd = hover();
            cmd.w_des[axis] = w_des;
            cmd.w_dot_des[axis] = w_dot_des;
            p.send(t - s, cmd);
            let got = p.predict(&level(Vec3::zeros()), t);
            assert_rel(
                got.q.scaled_axis()[axis],
                want,
                1e-7,
                &format!("axis {axis}, w_des {w_des}, w'_des {w_dot_des}"),
            );
        }
    }
}

/// `name` (a file of `scenarios/`) with a mean total latency of `total` s, `compensation` s
/// compensated and `variant` flying. On the paper preset the estimate's delay and its mean age
/// (half a sample period) are part of the total, as the preset makes its 32 ms
/// (docs/plant.md#the-paper-preset); the command latency is the rest.
fn with_latency(name: &str, total: f64, compensation: f64, variant: ControllerVariant) -> Scenario {
    let base = common::load(name);
    let estimate = base.plant().estimate;
    let age = if estimate.rate_hz > 0.0 { 0.5 / estimate.rate_hz } else { 0.0 };
    let mut file = base.file().clone();
    file.plant.latency = Some((total - estimate.delay - age).max(0.0));
    file.controller.latency_compensation = compensation;
    let mut s = Scenario::from_file(file, name).unwrap_or_else(|e| panic!("{e}"));
    s.set_controller(variant, Some(DragCoefficients::CIRCLE_ID));
    s
}

/// E_a, m; infinite for a crash.
fn e_a(s: &Scenario) -> f64 {
    let r = quadzen_sim::fly(s, |_, _| {});
    if r.crash.is_some() { f64::INFINITY } else { r.tracking.rmse }
}

/// The goal: compensation matched to the latency never makes the drag-aware
/// controller's E_a worse than none, on both presets, on the circle and the lemniscate, from
/// 10 to 70 ms (the sweep of docs/plant.md#latency-compensation, `--example latency_sweep`).
/// Before the prediction carried the controller's drag, k_h and the scenario's response, the
/// realistic circle was worse at every latency up to 35 ms (2.33 against 1.17 cm at 35 ms).
/// On the realistic circle, where the controller's D is nearly the plant's, compensation also
/// brings E_a back to the latency-free flight's (0.18 cm): measured 0.20 cm at 35 and 70 ms.
///
/// Catches: a prediction whose model disagrees with the controller's feed-forward.
#[test]
fn matched_compensation_never_worsens_the_drag_aware_controller() {
    let mut table = String::new();
    for name in ["circle", "lemniscate", "paper_circle", "paper_lemniscate"] {
        for ms in [10.0, 20.0, 35.0, 50.0, 70.0] {
            let total = 1e-3 * ms;
            let without = e_a(&with_latency(name, total, 0.0, ControllerVariant::DragAware));
            let with = e_a(&with_latency(name, total, total, ControllerVariant::DragAware));
            table += &format!("{name} {ms} ms: {:.2} -> {:.2} cm\n", 100.0 * without, 100.0 * with);
            assert!(
                with.is_finite() && with <= without,
                "{name}, {ms} ms: compensated {with:.4} m, not {without:.4} m"
            );
            if name == "circle" && ms >= 35.0 {
                assert!(with < 0.003, "{name}, {ms} ms: compensated {with:.4} m, not the latency-free 0.2 cm");
            }
        }
    }
    eprintln!("{table}");
}
