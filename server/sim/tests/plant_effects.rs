//! Every physical effect of the plant (`docs/plant.md`) against the behaviour its equation
//! predicts, so that removing the effect or flipping its sign fails a test
//! (`docs/checks.md#every-plant-effect-has-a-test`; `server/sim/mutants.py` checks that they do).
//!
//! Each test starts the plant in a state where the effect acts alone, or where the other
//! effects have a known closed form, and compares with that form. Conventions are those of
//! `frames`: world z up, body z along the thrust, `R = world_from_body`.
//!
//! Tolerances: the exponential and polynomial solutions are integrated by RK4 at 1 ms, whose
//! error (h^5 per step on rates of order 1/s) is below 1e-12, so 1e-9 passes a correct plant
//! and fails any missing term, whose size is of order 1e-3 or more. Instantaneous
//! accelerations are one forward step of `H` = 1e-6 s: truncation H |v''| / 2 relative to
//! |v'| is 1e-5 at most here (the fastest rate in these states is the motor's 1 / 0.033 s),
//! so they are checked at 1e-4 relative.

use quadzen_sim::control::RateCommand;
use quadzen_sim::frames::{GRAVITY, Quat, Vec3};
use quadzen_sim::plant::{
    Actuation, DragModel, EstimateParams, NoiseParams, Plant, PlantParams, RateLoopParams, State, WindParams,
};
use quadzen_sim::scenario::Scenario;

/// Forward-difference step for instantaneous derivatives, s.
const H: f64 = 1e-6;

/// Thrust of one rotor at hover, N.
fn hover_rotor_thrust(params: &PlantParams) -> f64 {
    params.vehicle.mass * GRAVITY / 4.0
}

/// Level, at 2 m, moving at `v` with rates `w` and the rotors at `rotor_thrust`.
fn level(v: Vec3, w: Vec3, rotor_thrust: [f64; 4]) -> State {
    State { p: Vec3::new(0.0, 0.0, 2.0), v, q: Quat::identity(), w, rotor_thrust }
}

/// A command of collective thrust `c_cmd` and body rates `w_des`, no angular acceleration.
fn command(c_cmd: f64, w_des: Vec3) -> RateCommand {
    RateCommand { c_cmd, w_des, w_dot_des: Vec3::zeros() }
}

/// A plant of `params` in `state` at t = 0 with `cmd` in effect.
fn started(params: PlantParams, state: State, cmd: RateCommand) -> Plant {
    let mut plant = Plant::new(params);
    plant.reset(state, 0.0, cmd, 7);
    plant
}

/// Per-rotor actuation with no motor lag and no gyroscopic torque: the rate loop and mixer
/// alone, so that each test switches on only what it checks.
fn rotors_only() -> PlantParams {
    PlantParams {
        actuation: Actuation::Rotors,
        drag_model: DragModel::Constant,
        motor_lag: false,
        gyroscopic: false,
        ..PlantParams::ideal()
    }
}

/// (dv/dt, dw/dt) now: one physics step of `H`.
fn derivatives(plant: &mut Plant) -> (Vec3, Vec3) {
    let (v0, w0) = (plant.state().v, plant.state().w);
    plant.physics_step(H);
    ((plant.state().v - v0) / H, (plant.state().w - w0) / H)
}

fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    let err = (got - want).abs();
    assert!(err <= tol * want.abs().max(1e-12), "{what}: got {got:.9e}, want {want:.9e}, |err| = {err:e}");
}

fn assert_abs(got: f64, want: f64, tol: f64, what: &str) {
    assert!((got - want).abs() <= tol, "{what}: got {got:.12e}, want {want:.12e} (tol {tol:e})");
}

// ---------------------------------------------------------------------------------------------
// Rotor drag, P (2), and wind (f) through the airspeed
// ---------------------------------------------------------------------------------------------

/// A level vehicle at rest holding c_cmd = g in a wind of 3 m/s along +x is pushed along +x,
/// because drag acts on the airspeed v - w: P (2) gives dv_x/dt = d_x (w_x - v_x), so
/// v_x(t) = w_x (1 - exp(-d_x t)). The thrust model P (5) uses the airspeed too:
/// v_h = (v - w)^T (x_B + y_B) = -w_x exp(-d_x t), so the vehicle climbs with
/// dv_z/dt = k_h v_h^2 and v_z(t) = k_h w_x^2 (1 - exp(-2 d_x t)) / (2 d_x).
///
/// Catches: v + w in place of v - w (pushed along -x), the wind left out of the drag or of v_h,
/// D removed or its sign flipped.
#[test]
fn wind_along_x_pushes_a_hovering_vehicle_along_x() {
    let wind_x = 3.0;
    let mut params = PlantParams::ideal();
    params.wind = WindParams { mean: [wind_x, 0.0, 0.0], ..WindParams::default() };
    let (d_x, k_h) = (params.drag[0], params.kh);
    let mut plant = started(params, level(Vec3::zeros(), Vec3::zeros(), [0.0; 4]), command(GRAVITY, Vec3::zeros()));

    // The drag the plant reports is the one P (2) gives: +d_x w_x along x_W.
    let drag = plant.drag_acceleration();
    assert_close(drag.x, d_x * wind_x, 1e-12, "reported drag along x");
    assert_abs(drag.y.abs() + drag.z.abs(), 0.0, 1e-15, "reported drag off x");

    let t = 1.0;
    plant.advance(t);
    let v = plant.state().v;
    assert!(v.x > 0.0, "the wind along +x must push the vehicle along +x, v = {v:?}");
    assert_abs(v.x, wind_x * (1.0 - (-d_x * t).exp()), 1e-9, "v_x after 1 s in wind"); // P (2)
    assert_abs(v.y, 0.0, 1e-12, "v_y after 1 s in wind");
    let climb = k_h * wind_x * wind_x * (1.0 - (-2.0 * d_x * t).exp()) / (2.0 * d_x); // P (5)
    assert_abs(v.z, climb, 1e-9, "v_z after 1 s in wind (k_h v_h^2 on the airspeed)");
}

/// The thrust model P (5), c = c_cmd + k_h v_h^2 with v_h = v^T (x_B + y_B): level at
/// v = (2, 1, 0) m/s, v_h = 3 m/s and the vehicle holding c_cmd = g accelerates up at
/// k_h v_h^2 = 9 k_h, not at k_h (v_x^2 + v_y^2) = 5 k_h (the public code's world-horizontal
/// speed, `docs/reference-choices.md#speed-in-the-thrust-model`). Rotated by 90 degrees of yaw
/// (x_B = y_W, y_B = -x_W), the same velocity gives v_h = 1 - 2 = -1 m/s.
///
/// Catches: k_h removed or its sign flipped, v_h taken from the world axes.
#[test]
fn thrust_grows_with_k_h_times_the_body_horizontal_speed_squared() {
    let v = Vec3::new(2.0, 1.0, 0.0);
    for (psi, v_h) in [(0.0, 3.0), (std::f64::consts::FRAC_PI_2, -1.0)] {
        let params = PlantParams::ideal();
        let k_h = params.kh;
        let mut state = level(v, Vec3::zeros(), [0.0; 4]);
        state.q = Quat::from_euler_angles(0.0, 0.0, psi);
        let mut plant = started(params, state, command(GRAVITY, Vec3::zeros()));
        assert_close(plant.collective_thrust(), GRAVITY + k_h * v_h * v_h, 1e-12, "reported c");
        let (a, _) = derivatives(&mut plant);
        // Drag stays horizontal (d_z = 0, level), so the vertical acceleration is k_h v_h^2.
        assert_close(a.z, k_h * v_h * v_h, 1e-4, &format!("dv_z/dt at yaw {psi}"));
    }
}

// ---------------------------------------------------------------------------------------------
// Effect (a): drag grows with rotor speed
// ---------------------------------------------------------------------------------------------

/// The D a level vehicle with four equal rotors at `rotor_thrust` feels: v(t) = v(0)
/// exp(-D_eff t) along each body axis, P (2) (no rates, no wind, d_z = 0 so the climb does not
/// feed back), measured over 0.5 s.
fn effective_drag(params: PlantParams, rotor_thrust: f64) -> (f64, f64) {
    let c_cmd = 4.0 * rotor_thrust / params.vehicle.mass;
    let v0 = Vec3::new(2.0, 2.0, 0.0);
    let mut plant = started(params, level(v0, Vec3::zeros(), [rotor_thrust; 4]), command(c_cmd, Vec3::zeros()));
    let t = 0.5;
    plant.advance(t);
    let v = plant.state().v;
    (-(v.x / v0.x).ln() / t, -(v.y / v0.y).ln() / t)
}

/// `drag_model = "rotor_speed"` (docs/plant.md, (a)): each rotor adds D/4 scaled by
/// Omega_i / Omega_hover = sqrt(f_i / f_hover), so with equal rotors D_eff = D sqrt(c / g). At
/// hover D_eff is the hover D; at the circle's c = 13.24 m/s^2 (P §VII-B) it is 1.162 times
/// that, and the realistic preset's hover D (0.468, 0.332) becomes the circle-identified
/// (0.544, 0.386) of P §VII-C (docs/plant.md, Why the realistic hover drag is (0.468, 0.332,
/// 0)). The constant model keeps D at any thrust.
///
/// Catches: the scale forced to 1, or applied to the constant model; a scale by thrust instead
/// of rotor speed (a factor 1.35 at the circle's thrust).
#[test]
fn drag_at_the_circles_thrust_is_the_hover_drag_times_the_rotor_speed_ratio() {
    let realistic = PlantParams { motor_lag: false, gyroscopic: false, ..PlantParams::realistic() };
    let [d_x, d_y, _] = realistic.drag;
    let f_hover = hover_rotor_thrust(&realistic);
    let c_circle = 13.24; // P §VII-B
    let f_circle = realistic.vehicle.mass * c_circle / 4.0;
    let factor = (c_circle / GRAVITY).sqrt();
    assert_close(factor, 1.162, 1e-3, "documented factor sqrt(13.24 / 9.81)");

    let (hx, hy) = effective_drag(realistic.clone(), f_hover);
    assert_close(hx, d_x, 1e-9, "rotor-speed d_x at hover");
    assert_close(hy, d_y, 1e-9, "rotor-speed d_y at hover");

    let (cx, cy) = effective_drag(realistic.clone(), f_circle);
    assert_close(cx, d_x * factor, 1e-9, "rotor-speed d_x at the circle's thrust");
    assert_close(cy, d_y * factor, 1e-9, "rotor-speed d_y at the circle's thrust");
    assert_close(cx, 0.544, 2e-3, "d_x at the circle's thrust against P §VII-C");
    assert_close(cy, 0.386, 2e-3, "d_y at the circle's thrust against P §VII-C");

    let constant = PlantParams { drag_model: DragModel::Constant, ..realistic };
    let (kx, ky) = effective_drag(constant, f_circle);
    assert_close(kx, d_x, 1e-9, "constant d_x at the circle's thrust");
    assert_close(ky, d_y, 1e-9, "constant d_y at the circle's thrust");
}

/// With unequal rotors the rotor-speed scale is the mean of the four sqrt(f_i / f_hover)
/// (docs/plant.md, (a)), not sqrt of the mean thrust: rotors at (1, 2, 1, 2) N against
/// f_hover = 1.496 N give 0.9870, where sqrt(1.5 / 1.496) = 1.0013. Level at v = (2, 0, 0),
/// dv_x/dt = -scale d_x v_x, P (2). The plant's reported drag is the same.
///
/// Catches: the per-rotor sum replaced by the collective, the reported drag's scale forced to 1.
#[test]
fn rotor_speed_drag_averages_the_four_rotor_speeds() {
    let params = PlantParams { drag_model: DragModel::RotorSpeed, motor_lag: true, ..rotors_only() };
    let f_hover = hover_rotor_thrust(&params);
    let d_x = params.drag[0];
    let f = [1.0, 2.0, 1.0, 2.0];
    let scale = f.iter().map(|fi| (fi / f_hover).sqrt()).sum::<f64>() / 4.0;
    let v_x = 2.0;
    let c_cmd = f.iter().sum::<f64>() / params.vehicle.mass;
    let mut plant = started(params, level(Vec3::new(v_x, 0.0, 0.0), Vec3::zeros(), f), command(c_cmd, Vec3::zeros()));
    assert_close(plant.drag_acceleration().x, -scale * d_x * v_x, 1e-12, "reported drag");
    let (a, _) = derivatives(&mut plant);
    assert_close(a.x, -scale * d_x * v_x, 1e-4, "dv_x/dt with rotors at (1, 2, 1, 2) N");
}

// ---------------------------------------------------------------------------------------------
// Effect (b): rotors, motor lag, limits
// ---------------------------------------------------------------------------------------------

/// First-order motors, f' = (f_cmd - f) / tau_m (docs/plant.md, (b)): from hover, a step of
/// c_cmd to 1.5 g moves each rotor to f_cmd + (f_hover - f_cmd) exp(-t / tau_m), and the
/// vehicle's climb lags with it: v_z(t) = (g / 2) (t - tau_m (1 - exp(-t / tau_m))).
///
/// Catches: motor lag removed (thrust at f_cmd at once, v_z = g t / 2), a wrong time constant.
#[test]
fn rotor_thrust_follows_a_step_with_the_motor_time_constant() {
    let params = PlantParams { motor_lag: true, ..rotors_only() };
    let tau_m = params.vehicle.motor_time_constant;
    let f_hover = hover_rotor_thrust(&params);
    let f_cmd = 1.5 * f_hover;
    let mut plant =
        started(params, level(Vec3::zeros(), Vec3::zeros(), [f_hover; 4]), command(1.5 * GRAVITY, Vec3::zeros()));
    let t = 0.05;
    plant.advance(t);
    let decay = (-t / tau_m).exp();
    for (i, f) in plant.state().rotor_thrust.iter().enumerate() {
        assert_abs(*f, f_cmd + (f_hover - f_cmd) * decay, 1e-7, &format!("rotor {i} thrust after {t} s"));
    }
    let v_z = 0.5 * GRAVITY * (t - tau_m * (1.0 - decay));
    assert_abs(plant.state().v.z, v_z, 1e-7, "climb rate behind the motors");
}

/// Rotor thrust limits [f_min, f_max] (docs/plant.md, (b)): a collective command beyond the
/// thrust-to-weight of 4 gives c_max = 4 f_max / m = 4 g, and a zero command gives the idle
/// c_min = 4 f_min / m (P (2) at rest, level: dv_z/dt = c - g).
///
/// Catches: the mixer's thrust limits removed.
#[test]
fn collective_thrust_saturates_at_the_rotor_limits() {
    let params = rotors_only();
    let c_max = params.vehicle.collective_max();
    let c_min = params.vehicle.collective_min();
    assert_close(c_max, 4.0 * GRAVITY, 1e-12, "c_max");
    for (c_cmd, c_want) in [(100.0, c_max), (0.0, c_min)] {
        let mut plant = started(
            params.clone(),
            level(Vec3::zeros(), Vec3::zeros(), [hover_rotor_thrust(&params); 4]),
            command(c_cmd, Vec3::zeros()),
        );
        let (a, _) = derivatives(&mut plant);
        assert_close(a.z, c_want - GRAVITY, 1e-9, &format!("dv_z/dt for c_cmd = {c_cmd}"));
        assert_close(plant.collective_thrust(), c_want, 1e-12, &format!("reported c for c_cmd = {c_cmd}"));
    }
}

// ---------------------------------------------------------------------------------------------
// Effect (c): the rate loop, and the rigid body's torque terms of P (4)
// ---------------------------------------------------------------------------------------------

/// The decay time constant of a rate step's error, from the error at 50 and 100 ms.
fn rate_step_time_constant(params: PlantParams, axis: usize) -> f64 {
    let f_hover = hover_rotor_thrust(&params);
    let mut w_des = Vec3::zeros();
    w_des[axis] = 1.0;
    let mut plant = started(params, level(Vec3::zeros(), Vec3::zeros(), [f_hover; 4]), command(GRAVITY, w_des));
    plant.advance(0.05);
    let e_50 = w_des[axis] - plant.state().w[axis];
    plant.advance(0.05);
    let e_100 = w_des[axis] - plant.state().w[axis];
    0.05 / (e_50 / e_100).ln()
}

/// The rate loop tau = J (K_p (w_des - w) + K_d (w'_des - w') + w'_des) + w x J w
/// (docs/plant.md, (c)) with w'_des = 0 and ideal motors gives (1 + K_d) w' = K_p (w_des - w):
/// a step's error decays with the time constant (1 + K_d) / K_p, 43.3 ms in roll and pitch
/// (K_p 30, K_d 0.3) and 100 ms in yaw (K_p 10, K_d 0). The 1 kHz loop with a backward
/// difference for w' shifts it by under 1 % (measured 43.07 and 99.50 ms); 2 % is allowed.
///
/// Catches: K_d removed (33.3 ms) or its sign flipped (23.3 ms), the rate loop's torque on
/// the wrong rotors (roll/pitch/yaw arm or spin signs of mixer and body disagreeing: no decay).
#[test]
fn rate_step_settles_with_time_constant_one_plus_kd_over_kp() {
    let params = rotors_only();
    let (kp, kd) = (params.rate_loop.kp, params.rate_loop.kd);
    for axis in 0..3 {
        let tau = rate_step_time_constant(params.clone(), axis);
        let want = (1.0 + kd[axis]) / kp[axis];
        eprintln!("rate step, axis {axis}: time constant {:.2} ms, (1 + K_d) / K_p = {:.2} ms", tau * 1e3, want * 1e3);
        assert_close(tau, want, 0.02, &format!("rate-step time constant, axis {axis}"));
    }
}

/// With the feed-forward w'_des the rate loop follows a ramp w_des = alpha t exactly: the
/// error and its derivative stay zero, so tau = J alpha and w' = alpha, P (4). The command is
/// refreshed before every physics step, as the flight controller's loop would see it. One axis
/// at a time, so that w x J w stays zero and the torque is constant over each step.
///
/// Catches: the w'_des feed-forward removed (the rate lags by about alpha (1 + K_d) / K_p).
#[test]
fn rate_loop_feed_forward_follows_a_rate_ramp_without_lag() {
    let params = rotors_only();
    let f_hover = hover_rotor_thrust(&params);
    let dt = 1e-3;
    for axis in 0..3 {
        let mut alpha = Vec3::zeros();
        alpha[axis] = 2.0;
        let mut plant =
            started(params.clone(), level(Vec3::zeros(), Vec3::zeros(), [f_hover; 4]), command(GRAVITY, Vec3::zeros()));
        for k in 0..100 {
            let t = k as f64 * dt;
            plant.send(RateCommand { c_cmd: GRAVITY, w_des: alpha * t, w_dot_des: alpha });
            plant.physics_step(dt);
            let err = (plant.state().w - alpha * (t + dt)).norm();
            assert!(err < 1e-9, "axis {axis}, step {k}: |w - alpha t| = {err:e}");
        }
    }
}

/// P (4)'s w x J w: a body turning about two axes at once keeps its rates only if the torque
/// cancels it. The rate loop adds w x J w (docs/plant.md, (c)), so holding w_des = w0 =
/// (2, 0, 5) rad/s keeps w = w0; without it (or without the term in the body) w_y drifts at
/// (J_z - J_x) w_x w_z / J_y = 6.7 rad/s^2 until K_p holds it 0.22 rad/s off. Checked for both
/// actuations.
///
/// Catches: w x J w removed from the rigid body or from either rate loop, or its sign flipped.
#[test]
fn rate_loop_holds_a_two_axis_rotation_against_the_euler_torque() {
    let w0 = Vec3::new(2.0, 0.0, 5.0);
    for params in [PlantParams::ideal(), rotors_only()] {
        let f_hover = hover_rotor_thrust(&params);
        let actuation = params.actuation;
        let mut plant = started(params, level(Vec3::zeros(), w0, [f_hover; 4]), command(GRAVITY, w0));
        plant.advance(0.1);
        let err = (plant.state().w - w0).norm();
        assert!(err < 1e-9, "{actuation:?}: |w - w0| = {err:e} after 0.1 s");
    }
}

/// P (4)'s rate-damping term -B w: with the rate loop's gain zero the torque is only w x J w
/// (which cancels the body's), so each rate decays as w_i(t) = w_i(0) exp(-B_i t / J_i).
///
/// Catches: B removed or its sign flipped.
#[test]
fn torque_drag_b_damps_the_body_rates() {
    let mut params = PlantParams::ideal();
    params.rate_loop.kp = [0.0; 3];
    params.torque_drag_b = [1e-3, 1e-3, 2e-3];
    let (b, j) = (Vec3::from(params.torque_drag_b), Vec3::from(params.vehicle.inertia));
    let w0 = Vec3::new(1.0, -1.0, 0.5);
    let mut plant = started(params, level(Vec3::zeros(), w0, [0.0; 4]), command(GRAVITY, w0));
    let t = 0.5;
    plant.advance(t);
    for i in 0..3 {
        assert_abs(plant.state().w[i], w0[i] * (-b[i] * t / j[i]).exp(), 1e-9, &format!("w[{i}] after {t} s"));
    }
}

/// P (4)'s airspeed torque -A R^T v: at rest in rates with the rate loop's gain zero, a level
/// vehicle at v = (2, 1, -0.5) m/s has w' = -A (R^T v) / J, per axis.
///
/// Catches: A removed or its sign flipped, A applied to the world-frame velocity.
#[test]
fn torque_drag_a_turns_the_body_against_the_airspeed() {
    let mut params = PlantParams::ideal();
    params.rate_loop.kp = [0.0; 3];
    params.torque_drag_a = [1e-3, 2e-3, 3e-3];
    let (a, j) = (Vec3::from(params.torque_drag_a), Vec3::from(params.vehicle.inertia));
    let v = Vec3::new(2.0, 1.0, -0.5);
    let psi = 0.7;
    let mut state = level(v, Vec3::zeros(), [0.0; 4]);
    state.q = Quat::from_euler_angles(0.0, 0.0, psi);
    let v_body = state.q.inverse() * v;
    let mut plant = started(params, state, command(GRAVITY, Vec3::zeros()));
    let (_, w_dot) = derivatives(&mut plant);
    for i in 0..3 {
        assert_close(w_dot[i], -a[i] * v_body[i] / j[i], 1e-4, &format!("w'[{i}]"));
    }
}

// ---------------------------------------------------------------------------------------------
// Gyroscopic torque tau_g, P (4)
// ---------------------------------------------------------------------------------------------

/// tau_g = w x h with h the rotors' angular momentum J_r sum(s_i Omega_i) z_B, s_i = +1 for a
/// rotor spinning about +z_B, Omega_i = sqrt(f_i / k_f); P (4) subtracts it. A rotor's yaw
/// reaction on the body is opposite to its spin, so rotors 1 and 3, whose thrust yaws the body
/// about -z_B (`Mixer`), spin about +z_B. With them at 2 N and rotors 0 and 2 at 1 N (a pure
/// yaw imbalance: no roll or pitch torque) h = J_r (2 sqrt(2 / k_f) - 2 sqrt(1 / k_f)) > 0,
/// and a roll rate w_x = 3 rad/s gives tau_g = (0, -w_x h, 0): the body pitches up at
/// w'_y = w_x h / J_y = 2.523 rad/s^2. The rate loop is told to hold w, so it adds no roll or
/// pitch torque; without tau_g w'_y is zero.
///
/// Catches: tau_g removed, its sign flipped, the rotors' spin directions swapped.
#[test]
fn gyroscopic_torque_pitches_a_rolling_vehicle_with_a_yaw_imbalance() {
    let w = Vec3::new(3.0, 0.0, 0.0);
    let f = [1.0, 2.0, 1.0, 2.0];
    for gyroscopic in [true, false] {
        let params = PlantParams { motor_lag: true, gyroscopic, ..rotors_only() };
        let (k_f, j_r, j_y) =
            (params.vehicle.thrust_coefficient, params.vehicle.rotor_inertia, params.vehicle.inertia[1]);
        let spin = [-1.0, 1.0, -1.0, 1.0];
        let h: f64 = j_r * f.iter().zip(spin).map(|(fi, s)| s * (fi / k_f).sqrt()).sum::<f64>();
        let c_cmd = f.iter().sum::<f64>() / params.vehicle.mass;
        let mut plant = started(params, level(Vec3::zeros(), w, f), command(c_cmd, w));
        let (_, w_dot) = derivatives(&mut plant);
        assert!(w_dot.z < 0.0, "rotors 1 and 3 at the higher thrust must yaw the body about -z_B: w' = {w_dot:?}");
        if gyroscopic {
            assert!(h > 0.0);
            assert_close(w_dot.y, w.x * h / j_y, 1e-3, "w'_y from tau_g");
            assert_close(w_dot.y, 2.523, 1e-3, "w'_y from tau_g, the number in the doc comment");
        } else {
            assert_abs(w_dot.y, 0.0, 1e-4, "w'_y without tau_g (w x J w as w_z builds up is 2 w_z ~ 1e-5)");
        }
        assert_abs(w_dot.x, 0.0, 1e-4, "w'_x: the imbalance is pure yaw");
    }
}

// ---------------------------------------------------------------------------------------------
// Effect (d): latency
// ---------------------------------------------------------------------------------------------

/// The control period of the scenarios, s (P §VII-A: 55 Hz).
const CONTROL_DT: f64 = 1.0 / 55.0;

/// Flies `cycles` control periods of the ideal plant at hover with `latency`, sending
/// c_cmd = g + 1 from cycle `step_at` on and g before. Returns v_z at the end of each cycle.
fn climb_after_a_thrust_step(latency: f64, step_at: usize, cycles: usize) -> Vec<f64> {
    let params = PlantParams { latency, ..PlantParams::ideal() };
    let hover = command(GRAVITY, Vec3::zeros());
    let mut plant = started(params, level(Vec3::zeros(), Vec3::zeros(), [0.0; 4]), hover);
    (0..cycles)
        .map(|k| {
            plant.send(if k < step_at { hover } else { command(GRAVITY + 1.0, Vec3::zeros()) });
            plant.advance(CONTROL_DT);
            plant.state().v.z
        })
        .collect()
}

/// Effect (d): a latency of k control periods delays the first response to a step command by
/// exactly k periods. The ideal plant at hover holds v_z = 0 exactly until the step acts; the
/// step of 1 m/s^2 sent at the start of cycle 3 acts from the start of cycle 3 + k, so v_z is
/// zero at the end of every earlier cycle and 1 m/s^2 x one period at the end of cycle 3 + k.
///
/// Catches: the latency removed or shortened, a command applied before it is due.
#[test]
fn latency_of_k_control_periods_delays_the_response_by_k_periods() {
    let step_at = 3;
    for k in 0..4 {
        let v_z = climb_after_a_thrust_step(k as f64 * CONTROL_DT, step_at, 10);
        let first = v_z.iter().position(|v| *v != 0.0);
        assert_eq!(first, Some(step_at + k), "latency {k} periods: v_z per cycle {v_z:?}");
        assert_abs(v_z[step_at + k], CONTROL_DT, 1e-12, &format!("latency {k} periods: v_z after one period"));
    }
}

/// The paper's 32 ms (P §VII-A) is 1.76 control periods: the step sent at the start of cycle 3
/// is due 32 ms later, and acts from the first physics step that starts at or after that. At
/// 1 kHz a period is 18 steps of 1.0101 ms, so that is step 32 after the send (32.3 ms), in
/// cycle 4: v_z stays zero to the end of cycle 3 and is 1 m/s^2 x 4 steps at the end of cycle 4.
///
/// Catches: the latency removed, rounded to whole periods, or applied late.
#[test]
fn latency_of_32_ms_acts_from_the_first_physics_step_due() {
    let latency = 0.032;
    let rate_hz = PlantParams::ideal().rate_loop.rate_hz;
    let steps_per_period = (CONTROL_DT * rate_hz).round();
    let dt = CONTROL_DT / steps_per_period;
    let first_step = (latency / dt).ceil();
    assert_eq!((steps_per_period, first_step), (18.0, 32.0));
    let v_z = climb_after_a_thrust_step(latency, 3, 6);
    assert_eq!(&v_z[..4], &[0.0; 4], "v_z before the step is due: {v_z:?}");
    assert_abs(v_z[4], (2.0 * steps_per_period - first_step) * dt, 1e-12, "v_z at the end of cycle 4");
}

// ---------------------------------------------------------------------------------------------
// Effect (e): estimate noise
// ---------------------------------------------------------------------------------------------

/// Standard deviation of the samples about zero.
fn rms(samples: &[f64]) -> f64 {
    (samples.iter().map(|x| x * x).sum::<f64>() / samples.len() as f64).sqrt()
}

/// The estimate is the truth plus zero-mean Gaussian noise of the configured standard
/// deviations (docs/plant.md, (e)), per axis; the attitude error is a rotation whose vector
/// has that standard deviation per axis. 20,000 draws pool 60,000 samples per quantity: the
/// sample standard deviation is within 0.3 % (1 sigma) of the true one, so 3 % is ten sigma.
///
/// Catches: a noise term removed, applied with another quantity's standard deviation, or
/// scaled.
#[test]
fn estimate_noise_has_the_configured_standard_deviations() {
    let noise = NoiseParams { position: 0.01, velocity: 0.05, attitude: 0.02, rate: 0.3 };
    let params = PlantParams { noise, ..PlantParams::ideal() };
    let truth = State {
        p: Vec3::new(1.0, -2.0, 3.0),
        v: Vec3::new(0.5, 0.2, -0.1),
        q: Quat::from_euler_angles(0.1, -0.2, 0.3),
        w: Vec3::new(0.4, 0.0, -0.3),
        rotor_thrust: [1.5; 4],
    };
    let mut plant = started(params, truth, command(GRAVITY, Vec3::zeros()));
    let (mut dp, mut dv, mut dq, mut dw) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..20_000 {
        let est = plant.estimate();
        dp.extend((est.p - truth.p).iter());
        dv.extend((est.v - truth.v).iter());
        dq.extend((truth.q.inverse() * est.q).scaled_axis().iter());
        dw.extend((est.w - truth.w).iter());
    }
    assert_eq!(*plant.state(), truth, "drawing estimates must not move the truth");
    for (what, samples, sigma) in [
        ("position", dp, noise.position),
        ("velocity", dv, noise.velocity),
        ("attitude", dq, noise.attitude),
        ("rate", dw, noise.rate),
    ] {
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        assert_abs(mean, 0.0, 0.03 * sigma, &format!("{what} noise mean"));
        assert_close(rms(&samples), sigma, 0.03, &format!("{what} noise standard deviation"));
    }
}

// ---------------------------------------------------------------------------------------------
// Effect (f): gusts
// ---------------------------------------------------------------------------------------------

/// The gusts are a stationary Ornstein–Uhlenbeck process per axis (docs/plant.md, (f)): about
/// the mean their standard deviation is `gust_std`, their autocorrelation at a lag of one
/// `gust_time_constant` is exp(-1) = 0.368, and a reset draws them from the stationary
/// distribution. Sampled at 100 Hz over 4,000 s with tau = 0.5 s (8,000 correlation times):
/// the standard deviation is within about 0.8 % (1 sigma) and the autocorrelation within about
/// 0.015, so 8 % and 0.06 leave four sigma or more; a time constant off by a factor 2 moves the
/// autocorrelation to 0.61 or 0.14. 4,000 resets check the stationary start to 5 %.
///
/// Catches: gusts removed, not advanced, not drawn at a reset, a wrong variance or time
/// constant in the discretisation.
#[test]
fn gusts_have_the_configured_standard_deviation_and_time_constant() {
    let wind = WindParams { mean: [1.0, -2.0, 0.0], gust_std: [2.0, 1.0, 0.5], gust_time_constant: 0.5 };
    let mut params = PlantParams { wind, ..PlantParams::ideal() };
    params.rate_loop.rate_hz = 100.0;
    let dt = 1.0 / params.rate_loop.rate_hz;
    let mean = Vec3::from(wind.mean);
    let lag = (wind.gust_time_constant / dt).round() as usize;

    let mut plant =
        started(params.clone(), level(Vec3::zeros(), Vec3::zeros(), [0.0; 4]), command(GRAVITY, Vec3::zeros()));
    let gusts: Vec<Vec3> = (0..400_000)
        .map(|_| {
            plant.physics_step(dt);
            plant.wind_velocity() - mean
        })
        .collect();
    let mut starts = Vec::new();
    for seed in 0..4_000 {
        plant.reset(level(Vec3::zeros(), Vec3::zeros(), [0.0; 4]), 0.0, command(GRAVITY, Vec3::zeros()), seed);
        starts.push(plant.wind_velocity() - mean);
    }
    for axis in 0..3 {
        let sigma = wind.gust_std[axis];
        let x: Vec<f64> = gusts.iter().map(|g| g[axis]).collect();
        let mean_err = x.iter().sum::<f64>() / x.len() as f64;
        assert_abs(mean_err, 0.0, 0.1 * sigma, &format!("axis {axis}: gust mean"));
        assert_close(rms(&x), sigma, 0.08, &format!("axis {axis}: gust standard deviation"));
        let corr = x.iter().zip(&x[lag..]).map(|(a, b)| a * b).sum::<f64>() / (x.len() - lag) as f64 / (sigma * sigma);
        assert_abs(corr, (-1.0f64).exp(), 0.06, &format!("axis {axis}: autocorrelation at one time constant"));
        let s: Vec<f64> = starts.iter().map(|g| g[axis]).collect();
        assert_close(rms(&s), sigma, 0.05, &format!("axis {axis}: gust standard deviation at a reset"));
    }
}

// ---------------------------------------------------------------------------------------------
// What the plant reports
// ---------------------------------------------------------------------------------------------

/// The drag and collective thrust the plant reports (`StepRecord::drag` and `c`, what the
/// viewer and the identification read) are those its dynamics apply: with every effect on, a
/// tilted vehicle in wind with unequal rotors and non-zero rates accelerates at
/// -g z_W + c z_B + drag, P (2).
///
/// Catches: the reported drag or thrust computed from the ground speed, without the rotor-speed
/// scale, or without k_h.
#[test]
fn reported_drag_and_thrust_are_those_the_dynamics_apply() {
    let mut params = PlantParams::realistic();
    params.drag[2] = 0.1;
    params.wind = WindParams { mean: [1.5, -2.0, 0.5], ..WindParams::default() };
    let state = State {
        p: Vec3::new(0.0, 0.0, 2.0),
        v: Vec3::new(3.0, -1.0, 0.5),
        q: Quat::from_euler_angles(0.3, -0.2, 0.8),
        w: Vec3::new(0.5, -0.3, 0.2),
        rotor_thrust: [1.2, 2.0, 1.6, 1.4],
    };
    let mut plant = started(params, state, command(11.0, state.w));
    let z_b = state.q * Vec3::z();
    let want = -GRAVITY * Vec3::z() + plant.collective_thrust() * z_b + plant.drag_acceleration();
    let (a, _) = derivatives(&mut plant);
    let err = (a - want).norm();
    assert!(err < 1e-4 * want.norm(), "dv/dt {a:?} against the reported forces {want:?}: |err| = {err:e}");
}

// ---------------------------------------------------------------------------------------------
// The `[plant]` keys
// ---------------------------------------------------------------------------------------------

/// A scenario with `plant` as its `[plant]` section.
fn plant_of(plant: &str) -> PlantParams {
    let text = format!(
        "name = \"t\"\n[episode]\nduration = 1.0\n[trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n\
         [plant]\n{plant}"
    );
    Scenario::from_toml(&text, "plant.toml").unwrap_or_else(|e| panic!("{e}")).plant().clone()
}

/// Every effect's `[plant]` key of docs/plant.md reaches the plant: from the `ideal` preset with
/// every effect switched on at values neither preset has, and from the `realistic` preset with
/// every effect switched off. The first case differs from `ideal` in every field, so a key the
/// scenario dropped would leave the preset's value and fail the comparison.
///
/// Catches: a `[plant]` key parsed but not applied, so the scenario cannot switch its effect.
#[test]
fn every_plant_key_reaches_the_plant() {
    let on = plant_of(
        "preset = \"ideal\"\n\
         drag = { dx = 0.3, dy = 0.2, dz = 0.1, kh = 0.02 }\n\
         drag_model = \"rotor_speed\"\n\
         torque_drag_a = [0.001, 0.002, 0.003]\n\
         torque_drag_b = [0.0001, 0.0002, 0.0003]\n\
         actuation = \"rotors\"\n\
         motor_lag = true\n\
         gyroscopic = true\n\
         rate_loop = { rate_hz = 2000.0, kp = [20.0, 21.0, 5.0], kd = [0.2, 0.1, 0.05] }\n\
         latency = 0.032\n\
         noise = { position = 0.01, velocity = 0.02, attitude = 0.03, rate = 0.04 }\n\
         wind = { mean = [1.0, -2.0, 0.5], gust_std = [0.5, 0.4, 0.3], gust_time_constant = 2.0 }\n\
         estimate = { rate_hz = 100.0, delay = 0.007 }\n\
         thrust_error = -0.03\n\
         thrust_error_rate = -0.0004\n\
         rotor_thrust_spread = [0.01, -0.02, 0.03, -0.04]\n\
         thrust_error_std = 0.015\n\
         thrust_error_time_constant = 3.0\n\
         drag_quadratic = [0.05, 0.06, 0.07]\n",
    );
    let want = PlantParams {
        drag: [0.3, 0.2, 0.1],
        kh: 0.02,
        drag_model: DragModel::RotorSpeed,
        torque_drag_a: [0.001, 0.002, 0.003],
        torque_drag_b: [0.0001, 0.0002, 0.0003],
        actuation: Actuation::Rotors,
        motor_lag: true,
        gyroscopic: true,
        rate_loop: RateLoopParams { rate_hz: 2000.0, kp: [20.0, 21.0, 5.0], kd: [0.2, 0.1, 0.05] },
        latency: 0.032,
        noise: NoiseParams { position: 0.01, velocity: 0.02, attitude: 0.03, rate: 0.04 },
        wind: WindParams { mean: [1.0, -2.0, 0.5], gust_std: [0.5, 0.4, 0.3], gust_time_constant: 2.0 },
        estimate: EstimateParams { rate_hz: 100.0, delay: 0.007 },
        thrust_error: -0.03,
        thrust_error_rate: -0.0004,
        rotor_thrust_spread: [0.01, -0.02, 0.03, -0.04],
        thrust_error_std: 0.015,
        thrust_error_time_constant: 3.0,
        drag_quadratic: [0.05, 0.06, 0.07],
        ..PlantParams::ideal()
    };
    assert_eq!(on, want, "ideal preset with every effect on");

    let off = plant_of(
        "preset = \"realistic\"\ndrag_model = \"constant\"\nactuation = \"ideal\"\nmotor_lag = false\ngyroscopic = false\n",
    );
    let want = PlantParams {
        drag_model: DragModel::Constant,
        actuation: Actuation::Ideal,
        motor_lag: false,
        gyroscopic: false,
        ..PlantParams::realistic()
    };
    assert_eq!(off, want, "realistic preset with every switch off");
}

// ---------------------------------------------------------------------------------------------
// Effect (g): a sampled, delayed estimate
// ---------------------------------------------------------------------------------------------

/// With `estimate = { rate_hz = 200, delay = 0.005 }` the controller sees, at every physics
/// step, the latest 5 ms sample whose 5 ms delay has passed: in steady flight at 1 m/s along x
/// (no drag, so the speed stays), the estimated x is the truth at that sample's time. Before
/// the first sample arrives it is the state at the reset.
///
/// Catches: the estimate not held between samples, delivered without its delay, or sampled at
/// another rate.
#[test]
fn sampled_estimate_is_the_last_200_hz_sample_delivered_after_its_delay() {
    let (rate_hz, delay) = (200.0, 0.005);
    let params = PlantParams {
        drag: [0.0; 3],
        kh: 0.0,
        estimate: EstimateParams { rate_hz, delay },
        noise: NoiseParams::default(),
        ..PlantParams::ideal()
    };
    let dt = 1.0 / params.rate_loop.rate_hz;
    let v = 1.0;
    let start = level(Vec3::new(v, 0.0, 0.0), Vec3::zeros(), [0.0; 4]);
    let mut plant = started(params, start, command(GRAVITY, Vec3::zeros()));
    assert_abs(plant.estimate().p.x, 0.0, 1e-12, "estimate at the reset");
    for k in 1..=60 {
        plant.physics_step(dt);
        let t = k as f64 * dt;
        // Samples are taken at multiples of 5 ms (from the reset); the latest delivered one was
        // taken at or before t - delay.
        let taken = ((t - delay + 1e-9) * rate_hz).floor() / rate_hz;
        let want = if taken < 0.0 { 0.0 } else { v * taken };
        assert_abs(plant.estimate().p.x, want, 1e-9, &format!("estimated x at t = {t:.3} s"));
        assert_abs(plant.state().p.x, v * t, 1e-9, "true x");
    }
}

// ---------------------------------------------------------------------------------------------
// Effect (h): thrust error
// ---------------------------------------------------------------------------------------------

/// With `thrust_error = e` the rotors give (1 + e) times what the mixer asks for: a hover
/// command at rest, level, accelerates upwards at `e g` once the rotors have their thrust.
///
/// Catches: the error removed, its sign flipped, or applied to the command instead of the
/// thrust.
#[test]
fn thrust_error_scales_the_thrust_the_rotors_give() {
    for e in [0.035, -0.05] {
        let params = PlantParams { thrust_error: e, ..rotors_only() };
        let hover = hover_rotor_thrust(&params);
        let at_rest = level(Vec3::zeros(), Vec3::zeros(), [hover; 4]);
        let mut plant = started(params, at_rest, command(GRAVITY, Vec3::zeros()));
        let (v_dot, _) = derivatives(&mut plant);
        // The first step applies the command with no motor lag.
        assert_close(v_dot.z, e * GRAVITY, 1e-4, &format!("dv_z/dt with thrust_error {e}"));
        assert_close(plant.state().rotor_thrust[0], (1.0 + e) * hover, 1e-12, "rotor thrust");
    }
}

// ---------------------------------------------------------------------------------------------
// Effects (j) battery sag, (k) rotor spread, (l) quadratic airframe drag
// ---------------------------------------------------------------------------------------------

/// Battery sag: with `thrust_error_rate = r` the rotors give (1 + e + r t) times what the
/// mixer asks for at time t. A hover command at t = 0 and at t = 20 s: the rotor thrust and
/// the vertical acceleration follow the drifted gain.
///
/// Catches: the drift removed, its sign flipped, or the time not the plant's.
#[test]
fn battery_sag_drifts_the_thrust_error_linearly_in_time() {
    let (e, r) = (0.02, -0.0015);
    let params = PlantParams { thrust_error: e, thrust_error_rate: r, ..rotors_only() };
    let hover = hover_rotor_thrust(&params);
    for t0 in [0.0, 20.0] {
        let mut plant = Plant::new(params.clone());
        plant.reset(level(Vec3::zeros(), Vec3::zeros(), [hover; 4]), t0, command(GRAVITY, Vec3::zeros()), 7);
        let (v_dot, _) = derivatives(&mut plant);
        let gain = e + r * t0;
        assert_close(v_dot.z, gain * GRAVITY, 1e-4, &format!("dv_z/dt at t = {t0} s"));
        assert_close(plant.state().rotor_thrust[0], (1.0 + gain) * hover, 1e-12, &format!("rotor thrust at {t0} s"));
    }
}

/// Battery ripple: a common thrust error that fluctuates about the drift as a stationary
/// Ornstein–Uhlenbeck process of standard deviation `thrust_error_std` and correlation time
/// `thrust_error_time_constant`, the same on all four rotors. Read from the rotor thrusts of a
/// hover command (no motor lag: the thrust is the command times the gain), sampled at 100 Hz
/// over 4,000 s with tau = 0.5 s; the tolerances are those of the gusts' test (four sigma).
///
/// Catches: the ripple removed, not advanced, with the wrong variance, or not common to the
/// rotors.
#[test]
fn battery_ripple_is_a_common_thrust_error_with_its_std_and_time_constant() {
    let (sigma, tau) = (0.03, 0.5);
    let mut params = PlantParams { thrust_error_std: sigma, thrust_error_time_constant: tau, ..rotors_only() };
    params.rate_loop.rate_hz = 100.0;
    let dt = 1.0 / params.rate_loop.rate_hz;
    let hover = hover_rotor_thrust(&params);
    let lag = (tau / dt).round() as usize;
    let mut plant = started(params, level(Vec3::zeros(), Vec3::zeros(), [hover; 4]), command(GRAVITY, Vec3::zeros()));
    let x: Vec<f64> = (0..400_000)
        .map(|_| {
            plant.physics_step(dt);
            let f = plant.state().rotor_thrust;
            assert!(f.iter().all(|fi| *fi == f[0]), "the ripple differs between rotors: {f:?}");
            f[0] / hover - 1.0
        })
        .collect();
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    assert_abs(mean, 0.0, 0.1 * sigma, "ripple mean");
    assert_close(rms(&x), sigma, 0.08, "ripple standard deviation");
    let corr = x.iter().zip(&x[lag..]).map(|(a, b)| a * b).sum::<f64>() / (x.len() - lag) as f64 / (sigma * sigma);
    assert_abs(corr, (-1.0f64).exp(), 0.06, "ripple autocorrelation at one time constant");
}

/// Rotor spread: rotor i gives (1 + s_i) times its command. With the left rotors 3 % strong
/// and the right ones 3 % weak, a hover command at rest gives the roll torque
/// l_y (sum over the left rotors minus the right ones) = l_y 4 (0.03 f_hover), so
/// dw_x/dt = that / J_x, and the collective is unchanged (the errors sum to zero).
///
/// Catches: the spread removed, applied with the wrong sign or to the wrong rotors.
#[test]
fn rotor_spread_gives_each_rotor_its_own_thrust_and_a_torque() {
    let s = 0.03;
    let params = PlantParams { rotor_thrust_spread: [s, s, -s, -s], ..rotors_only() };
    let hover = hover_rotor_thrust(&params);
    let (l_y, j_x) = (params.vehicle.arm_y, params.vehicle.inertia[0]);
    let mut plant = started(params, level(Vec3::zeros(), Vec3::zeros(), [hover; 4]), command(GRAVITY, Vec3::zeros()));
    let (v_dot, w_dot) = derivatives(&mut plant);
    let f = plant.state().rotor_thrust;
    for (i, want) in [(1.0 + s) * hover, (1.0 + s) * hover, (1.0 - s) * hover, (1.0 - s) * hover].iter().enumerate() {
        assert_close(f[i], *want, 1e-12, &format!("rotor {i}"));
    }
    assert_close(w_dot.x, l_y * 4.0 * s * hover / j_x, 1e-4, "dw_x/dt");
    assert_abs(v_dot.z, 0.0, 1e-6, "dv_z/dt");
}

/// Quadratic airframe drag: level, at rest in still air but moving at v along x_B and y_B,
/// the drag is -(d + k |v|) v per axis: dv/dt = -(d_x + k_x |v|) v_x along x, and the same
/// along y, with |v| = sqrt(v_x^2 + v_y^2).
///
/// Catches: the term removed, its sign flipped, or the speed not the airspeed's magnitude.
#[test]
fn quadratic_airframe_drag_grows_with_the_speed_times_the_velocity() {
    let (d, k) = ([0.2, 0.1, 0.0], [0.08, 0.1, 0.0]);
    let params = PlantParams { drag: d, kh: 0.0, drag_quadratic: k, ..rotors_only() };
    let hover = hover_rotor_thrust(&params);
    let v = Vec3::new(3.0, -2.0, 0.0);
    let mut plant = started(params, level(v, Vec3::zeros(), [hover; 4]), command(GRAVITY, Vec3::zeros()));
    let a = plant.drag_acceleration();
    let speed = v.norm();
    assert_close(a.x, -(d[0] + k[0] * speed) * v.x, 1e-12, "drag acceleration x");
    assert_close(a.y, -(d[1] + k[1] * speed) * v.y, 1e-12, "drag acceleration y");
    let (v_dot, _) = derivatives(&mut plant);
    assert_close(v_dot.x, -(d[0] + k[0] * speed) * v.x, 1e-4, "dv_x/dt");
    assert_close(v_dot.y, -(d[1] + k[1] * speed) * v.y, 1e-4, "dv_y/dt");
}
