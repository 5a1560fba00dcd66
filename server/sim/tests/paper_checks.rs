//! The verification checks of `docs/checks.md` (what each asserts and the bug it would catch),
//! against the paper (Faessler, Franchi, Scaramuzza, RA-L 2018) and its technical report:
//! TR (34)–(108) for the reference inputs and TR §4 for the special cases.
//!
//! The mixer checks live in `src/plant/mixer.rs`, and the finite-difference checks of the
//! trajectory derivatives live in the trajectory module; neither is repeated here.
//!
//! Tolerances are stated where they are used. Identities that hold exactly in the algebra are
//! checked at 1e-12 relative where a few operations separate the two sides, and at 1e-9 where
//! quaternion conversions and gains of order 10 intervene: far above round-off (1e-16 per
//! operation) and far below any wrong term. Finite differences use a
//! central step h = 1e-4 s: truncation h^2/6 |f'''| with |f'''| of order 10..100 gives
//! 1e-7..2e-6, round-off 1e-16 |f| / h gives 1e-12, so 2e-5 (relative to max(1, |f'|)) passes
//! a correct derivative with margin and fails any wrong term, whose size is of order |f'|.

use quadzen_sim::CrashLimits;
use quadzen_sim::Flight;
use quadzen_sim::control::{
    ControlOutput, Controller, ControllerParams, DragCoefficients, Estimate, Gains, RateCommand, ReferenceInputs,
    reference_inputs,
};
use quadzen_sim::frames::{GRAVITY, Mat3, Quat, Vec3, skew};
use quadzen_sim::plant::{Plant, PlantParams, State};
use quadzen_sim::trajectory::{FlatOutput, HeadingSpec, PathSpec, Reference};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// Builds a reference from the TOML of a `[trajectory]` and a `[heading]` table.
fn reference(path: &str, heading: &str) -> Reference {
    let path: PathSpec = toml::from_str(path).expect("trajectory TOML should parse");
    let heading: HeadingSpec = toml::from_str(heading).expect("heading TOML should parse");
    path.build(&heading).expect("trajectory should build")
}

const HEADING_ZERO: &str = "kind = \"constant\"\npsi = 0.0";

/// The paper's circle, r = 1.8 m, horizontal, at `speed` m/s, constant heading 0.
fn circle(speed: f64) -> Reference {
    reference(&format!("kind = \"circle\"\nradius = 1.8\nspeed = {speed:.6}\ncenter = [0.0, 0.0, 2.0]"), HEADING_ZERO)
}

/// The paper's Gerono lemniscate (a = 2, 4 m/s maximum, phi = sqrt(2) t), heading 0.
fn lemniscate() -> Reference {
    reference("kind = \"lemniscate\"", HEADING_ZERO)
}

/// The 4 m/s circle with the heading turning at 0.8 rad/s (psi' != 0).
fn circle_heading_rate() -> Reference {
    reference("kind = \"circle\"\nradius = 1.8\nspeed = 4.0", "kind = \"rate\"\npsi0 = 0.3\nrate = 0.8")
}

/// Named trajectories for the finite-difference checks: each exercises different terms
/// (constant psi; psi' != 0; psi'' != 0; a tilted plane; a non-periodic mix of axes).
fn named_trajectories() -> Vec<(&'static str, Reference)> {
    vec![
        ("circle 4 m/s", circle(4.0)),
        ("lemniscate", lemniscate()),
        ("circle 4 m/s, heading rate 0.8 rad/s", circle_heading_rate()),
        ("lemniscate, heading along velocity (psi'' != 0)", reference("kind = \"lemniscate\"", "kind = \"velocity\"")),
        (
            "vertical yz circle 2.5 m/s, heading rate -0.5 rad/s",
            reference(
                "kind = \"circle\"\nradius = 1.8\nspeed = 2.5\nplane = \"vertical_yz\"",
                "kind = \"rate\"\nrate = -0.5",
            ),
        ),
        ("random, seed 7", reference("kind = \"random\"\nseed = 7", "kind = \"rate\"\nrate = 0.4")),
    ]
}

/// Drag models for the finite-difference checks: none, the paper's circle-identified one
/// (d_x != d_y, d_z = 0) and a stronger one with d_z != 0 so that every term of TR (63)–(108)
/// is non-zero.
fn drag_models() -> [(&'static str, DragCoefficients); 3] {
    [
        ("no drag", DragCoefficients::NONE),
        ("circle-identified", DragCoefficients::CIRCLE_ID),
        ("strong, d_z != 0", DragCoefficients { dx: 0.8, dy: 0.3, dz: 0.15, kh: 0.012 }),
    ]
}

/// A flat output that is a quartic polynomial in time (constant snap) with a quadratic
/// heading: every derivative is exact, so any state can be put on a smooth trajectory.
#[derive(Debug, Clone, Copy)]
struct Polynomial {
    p: Vec3,
    v: Vec3,
    a: Vec3,
    j: Vec3,
    s: Vec3,
    psi: f64,
    psi_dot: f64,
    psi_ddot: f64,
}

impl Polynomial {
    fn sample(&self, t: f64) -> FlatOutput {
        let (t2, t3, t4) = (t * t / 2.0, t * t * t / 6.0, t * t * t * t / 24.0);
        FlatOutput {
            p: self.p + self.v * t + self.a * t2 + self.j * t3 + self.s * t4,
            v: self.v + self.a * t + self.j * t2 + self.s * t3,
            a: self.a + self.j * t + self.s * t2,
            j: self.j + self.s * t,
            s: self.s,
            psi: self.psi + self.psi_dot * t + self.psi_ddot * t2,
            psi_dot: self.psi_dot + self.psi_ddot * t,
            psi_ddot: self.psi_ddot,
        }
    }

    /// The flat output at t = 0.
    fn flat(&self) -> FlatOutput {
        self.sample(0.0)
    }
}

/// A small deterministic generator (SplitMix64) for "random-ish" test inputs.
struct SplitMix(u64);

impl SplitMix {
    /// Uniform in [-1, 1).
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn vec(&mut self, scale: f64) -> Vec3 {
        Vec3::new(self.next(), self.next(), self.next()) * scale
    }
}

/// A generic upright polynomial trajectory: moderate velocity, acceleration, jerk and snap.
fn random_polynomial(seed: u64) -> Polynomial {
    let mut rng = SplitMix(seed);
    Polynomial {
        p: rng.vec(2.0),
        v: rng.vec(4.0),
        a: rng.vec(5.0),
        j: rng.vec(10.0),
        s: rng.vec(20.0),
        psi: 3.0 * rng.next(),
        psi_dot: rng.next(),
        psi_ddot: 2.0 * rng.next(),
    }
}

/// Polynomial trajectories whose states are away from hover: inverted flight (z_W . alpha < 0,
/// TR §4) and a state where alpha and beta point opposite ways (a + g z_W = -k v with
/// d_y < k < d_x, here a fast descent). There TR (34)–(35) give y_C . y_B < 0, where the signed
/// coefficient C_3 = y_C . y_B and the norm ||y_C x z_B|| of TR (76) differ
/// (docs/reference-choices.md, Coefficient C_3).
fn special_polynomials() -> Vec<(&'static str, Polynomial)> {
    let mut rng = SplitMix(99);
    let inverted = Polynomial {
        p: Vec3::new(0.0, 0.0, 5.0),
        v: Vec3::new(2.0, 1.0, 0.5),
        a: Vec3::new(1.0, -0.5, -2.0 * GRAVITY),
        j: rng.vec(8.0),
        s: rng.vec(15.0),
        psi: 0.4,
        psi_dot: 0.3,
        psi_ddot: -0.2,
    };
    let v = Vec3::new(1.0, 0.5, -20.0);
    let k = 0.5 * (DragCoefficients::CIRCLE_ID.dx + DragCoefficients::CIRCLE_ID.dy);
    let opposite = Polynomial {
        p: Vec3::new(0.0, 0.0, 50.0),
        v,
        a: -k * v - GRAVITY * Vec3::z(),
        j: rng.vec(3.0),
        s: rng.vec(5.0),
        psi: -0.7,
        psi_dot: 0.6,
        psi_ddot: 0.3,
    };
    vec![("inverted flight", inverted), ("y_C . y_B < 0", opposite)]
}

/// The reference inputs with the estimate on the world axes (the tie-breaker of TR §4 does
/// not act on any of the regular trajectories used here).
fn ff(flat: &FlatOutput, drag: &DragCoefficients) -> ReferenceInputs {
    reference_inputs(flat, drag, &Vec3::x(), &Vec3::z())
}

/// The vector w of a skew-symmetric matrix [w]x.
fn vee(m: &Mat3) -> Vec3 {
    Vec3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) * 0.5
}

/// Asserts |got - want| <= tol * max(1, |want|).
fn assert_vec_close(got: &Vec3, want: &Vec3, tol: f64, what: &str) {
    let err = (got - want).norm();
    assert!(err <= tol * want.norm().max(1.0), "{what}: got {got:?}, want {want:?}, |err| = {err:e} (tol {tol:e})");
}

fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    let err = (got - want).abs();
    assert!(err <= tol * want.abs().max(1.0), "{what}: got {got}, want {want}, |err| = {err:e} (tol {tol:e})");
}

/// The angle between two attitudes, rad (sign of the quaternion ignored).
fn attitude_angle(a: &Quat, b: &Quat) -> f64 {
    a.angle_to(b)
}

/// The estimate that sits exactly on the reference state of `flat` under `drag`.
fn on_reference(flat: &FlatOutput, drag: &DragCoefficients) -> (ReferenceInputs, Estimate) {
    let r = ff(flat, drag);
    let est = Estimate { p: flat.p, v: flat.v, q: r.q_world_from_body, w: r.w_body };
    (r, est)
}

/// The drag model of a plant, as its controller should know it.
fn plant_drag(plant: &PlantParams) -> DragCoefficients {
    DragCoefficients { dx: plant.drag[0], dy: plant.drag[1], dz: plant.drag[2], kh: plant.kh }
}

/// The ideal plant with its rate loop (and so its physics step) at `rate_hz`.
fn ideal_plant(rate_hz: f64) -> PlantParams {
    let mut plant = PlantParams::ideal();
    plant.rate_loop.rate_hz = rate_hz;
    plant
}

/// Position-error statistics of one flight, m.
#[derive(Debug, Clone, Copy)]
struct Tracking {
    max: f64,
    rms: f64,
    last: f64,
}

/// Flies `reference` for `duration` s from the exact initial state, the controller evaluated
/// at `control_hz` (equal to the plant's rate-loop rate here, so every physics step gets a
/// fresh command). Errors are those at the start of each control step plus the final one.
fn fly(
    plant: PlantParams,
    drag: DragCoefficients,
    gains: Gains,
    reference: Reference,
    control_hz: f64,
    duration: f64,
) -> Tracking {
    let mut flight = Flight::new(
        plant,
        ControllerParams { drag, gains, ..ControllerParams::default() },
        reference,
        control_hz,
        CrashLimits::default(),
    );
    flight.reset(0);
    let steps = (duration * control_hz).round() as usize;
    let (mut max, mut sum_sq) = (0.0_f64, 0.0);
    for _ in 0..steps {
        let e = flight.step().e_p;
        max = max.max(e);
        sum_sq += e * e;
    }
    let last = (flight.plant().state().p - flight.reference_now().p).norm();
    Tracking { max: max.max(last), rms: (sum_sq / steps as f64).sqrt(), last }
}

/// Flies like [`fly`] but drives the plant directly, with the reference for each command
/// sampled at `t + offset * dt` inside the hold interval [t, t + dt] (the estimate is always
/// the one at t). `offset = 0` is exactly what `Flight` does; `offset = 0.5` samples the
/// middle of the interval, the midpoint rule for the held command.
fn fly_sampled(
    plant: PlantParams,
    drag: DragCoefficients,
    gains: Gains,
    reference: &Reference,
    control_hz: f64,
    duration: f64,
    offset: f64,
) -> Tracking {
    let controller = Controller::new(ControllerParams { drag, gains, ..ControllerParams::default() });
    let mut plant = Plant::new(plant);
    // The initial state of `Flight::reset`: exactly on the reference.
    let flat = reference.sample(0.0);
    let r = ff(&flat, &drag);
    let cmd = RateCommand { c_cmd: r.c_cmd, w_des: r.w_body, w_dot_des: r.w_dot_body };
    let mut state = State { p: flat.p, v: flat.v, q: r.q_world_from_body, w: r.w_body, rotor_thrust: [0.0; 4] };
    state.rotor_thrust = plant.trimmed_rotors(&state.w, &cmd);
    plant.reset(state, 0.0, cmd, 0);

    let dt = 1.0 / control_hz;
    let steps = (duration * control_hz).round() as usize;
    let (mut max, mut sum_sq) = (0.0_f64, 0.0);
    for _ in 0..steps {
        let t = plant.time();
        let e = (plant.state().p - reference.sample(t).p).norm();
        max = max.max(e);
        sum_sq += e * e;
        let est = plant.estimate();
        let out = controller.compute(&reference.sample(t + offset * dt), &est);
        plant.send(out.command);
        plant.advance(dt);
    }
    let last = (plant.state().p - reference.sample(plant.time()).p).norm();
    Tracking { max: max.max(last), rms: (sum_sq / steps as f64).sqrt(), last }
}

/// Sample times spread over `[0, span]`, avoiding any special alignment with the periods.
fn sample_times(span: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |k| 0.0137 + span * k as f64 / n as f64)
}

fn mat_is_finite(m: &Mat3) -> bool {
    m.iter().all(|x| x.is_finite())
}

fn vec_is_finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn quat_is_finite(q: &Quat) -> bool {
    q.coords.iter().all(|x| x.is_finite())
}

fn reference_inputs_are_finite(r: &ReferenceInputs) -> bool {
    mat_is_finite(&r.world_from_body)
        && quat_is_finite(&r.q_world_from_body)
        && [r.c, r.c_cmd, r.c_dot].iter().all(|x| x.is_finite())
        && vec_is_finite(&r.w_body)
        && vec_is_finite(&r.w_dot_body)
}

fn control_output_is_finite(out: &ControlOutput) -> bool {
    out.command.is_finite()
        && reference_inputs_are_finite(&out.reference)
        && quat_is_finite(&out.q_des)
        && vec_is_finite(&out.a_des)
}

/// Asserts that `r` is a rotation: R^T R = I and det R = 1 (1e-9: a few ulps after the
/// normalisations and cross products that build it), and that the quaternion is the same
/// rotation.
fn assert_rotation(r: &Mat3, q: &Quat, what: &str) {
    let ortho = (r.transpose() * r - Mat3::identity()).norm();
    assert!(ortho < 1e-9, "{what}: |R^T R - I| = {ortho:e}, R = {r}");
    let det = r.determinant();
    assert!((det - 1.0).abs() < 1e-9, "{what}: det R = {det}");
    let from_q = q.to_rotation_matrix().into_inner();
    let diff = (from_q - r).norm();
    assert!(diff < 1e-9, "{what}: quaternion and matrix differ by {diff:e}");
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Zero drag reduces to the nominal rates.
// ---------------------------------------------------------------------------------------------

/// With D = 0, TR (66)–(67) reduce to the drag-free body rates w_x = -y_B . j / c and
/// w_y = x_B . j / c (Mellinger–Kumar, corrected), and TR (68) to w_z from TR (62) with
/// ||y_C x z_B|| = |y_C . y_B|. Also the thrust is then c = |a + g z_W| along z_B.
#[test]
fn zero_drag_reduces_to_nominal_rates() {
    let mut flats: Vec<(String, FlatOutput)> = Vec::new();
    for (name, reference) in [
        ("circle 4 m/s", circle(4.0)),
        ("lemniscate", lemniscate()),
        ("circle with heading rate", circle_heading_rate()),
    ] {
        for t in sample_times(5.0, 17) {
            flats.push((format!("{name} at t = {t:.3}"), reference.sample(t)));
        }
    }
    for seed in 1..=20 {
        flats.push((format!("random polynomial {seed}"), random_polynomial(seed).flat()));
    }

    for (what, flat) in &flats {
        let r = ff(flat, &DragCoefficients::NONE);
        let (x_b, y_b, z_b) = (
            r.world_from_body.column(0).into_owned(),
            r.world_from_body.column(1).into_owned(),
            r.world_from_body.column(2).into_owned(),
        );
        let thrust = flat.a + GRAVITY * Vec3::z();
        // Without drag alpha = beta = a + g z_W, so z_B is along it and c is its norm.
        assert_close(r.c, thrust.norm(), 1e-12, &format!("{what}: c"));
        assert_vec_close(&z_b, &thrust.normalize(), 1e-12, &format!("{what}: z_B"));
        // Round-off only: the closed forms divide the same products by the same c.
        let w_x = -y_b.dot(&flat.j) / r.c;
        let w_y = x_b.dot(&flat.j) / r.c;
        let (sin_psi, cos_psi) = flat.psi.sin_cos();
        let x_c = Vec3::new(cos_psi, sin_psi, 0.0);
        let y_c = Vec3::new(-sin_psi, cos_psi, 0.0);
        let w_z = (flat.psi_dot * x_c.dot(&x_b) + w_y * y_c.dot(&z_b)) / y_c.dot(&y_b);
        let scale = r.w_body.norm().max(1.0);
        assert!((r.w_body.x - w_x).abs() < 1e-12 * scale, "{what}: w_x {} vs {w_x}", r.w_body.x);
        assert!((r.w_body.y - w_y).abs() < 1e-12 * scale, "{what}: w_y {} vs {w_y}", r.w_body.y);
        assert!((r.w_body.z - w_z).abs() < 1e-12 * scale, "{what}: w_z {} vs {w_z}", r.w_body.z);
        // And c_cmd = c (k_h = 0), c' = z_B . j (TR (99) with D = 0).
        assert_eq!(r.c_cmd, r.c, "{what}: c_cmd with k_h = 0");
        assert_close(r.c_dot, z_b.dot(&flat.j), 1e-12, &format!("{what}: c_dot"));
    }
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Steady level flight.
// ---------------------------------------------------------------------------------------------

/// v = (5, 0, 0), a = j = s = 0, psi = 0 with the circle-identified D and k_h.
///
/// Exactly: x_B is along (g, 0, -d_x v), so tan(tilt) = d_x v / g; y_B = y_W; c = g cos(tilt)
/// (d_z = 0); and the crate's k_h term uses v_h = v . (x_B + y_B) = v cos(tilt) (P (5), plant
/// and controller alike), so c_cmd = c - k_h v^2 cos^2(tilt) = 9.2444. 9.23 would be
/// c - k_h v^2, the world-horizontal-speed convention of the paper's public code
/// (docs/reference-choices.md, Speed in the thrust model).
#[test]
fn steady_flight_at_5_mps() {
    let d = DragCoefficients::CIRCLE_ID;
    assert_eq!((d.dx, d.dy, d.dz, d.kh), (0.544, 0.386, 0.0, 0.009));
    let speed = 5.0;
    let flat = FlatOutput { p: Vec3::new(0.0, 0.0, 2.0), v: Vec3::new(speed, 0.0, 0.0), ..FlatOutput::default() };
    let r = ff(&flat, &d);
    let (x_b, y_b, z_b) = (
        r.world_from_body.column(0).into_owned(),
        r.world_from_body.column(1).into_owned(),
        r.world_from_body.column(2).into_owned(),
    );

    // Exact values.
    let tan_tilt = d.dx * speed / GRAVITY;
    let cos_tilt = 1.0 / (1.0 + tan_tilt * tan_tilt).sqrt();
    let sin_tilt = tan_tilt * cos_tilt;
    let c = GRAVITY * cos_tilt;
    let v_h = speed * cos_tilt;
    let c_cmd = c - d.kh * v_h * v_h;
    // Rotation built from normalised cross products: round-off only.
    let tol = 1e-12;
    assert_vec_close(&x_b, &Vec3::new(cos_tilt, 0.0, -sin_tilt), tol, "x_B");
    assert_vec_close(&y_b, &Vec3::y(), tol, "y_B");
    assert_vec_close(&z_b, &Vec3::new(sin_tilt, 0.0, cos_tilt), tol, "z_B");
    assert_close(z_b.x / z_b.z, tan_tilt, tol, "tan(tilt)");
    assert_close(r.c, c, tol, "c");
    assert_close(r.c_cmd, c_cmd, tol, "c_cmd");
    assert_eq!(r.c_dot, 0.0, "c_dot");
    assert_eq!(r.w_body, Vec3::zeros(), "w");
    assert_eq!(r.w_dot_body, Vec3::zeros(), "w_dot");

    // The rounded numbers of docs/checks.md, each within half a unit of its last digit.
    assert!((z_b.x / z_b.z - 0.277).abs() <= 0.0005, "tan(tilt) = {}", z_b.x / z_b.z);
    assert!((r.c - 9.45).abs() <= 0.005, "c = {}", r.c);
    // c_cmd: 9.2444 here; 9.23 = c - k_h |v|^2 belongs to the public code's convention.
    assert!((r.c_cmd - 9.244).abs() <= 0.0005, "c_cmd = {}", r.c_cmd);
    assert!(((r.c - d.kh * speed * speed) - 9.23).abs() <= 0.005);
    assert!((r.c_cmd - 9.23).abs() > 0.01, "k_h term should use v . (x_B + y_B), P (5)");
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Finite differences (of the reference inputs along trajectories).
// ---------------------------------------------------------------------------------------------

/// Central-difference step, s (see the file header for the error budget).
const H: f64 = 1e-4;
/// Relative tolerance of the finite-difference checks (see the file header).
const FD_TOL: f64 = 2e-5;

/// A trajectory as a function of time.
type Sampler = Box<dyn Fn(f64) -> FlatOutput>;

/// Runs `check` at sample times of every (trajectory, drag model) pair, handing it the
/// reference inputs at t - H, t and t + H. Also runs it on the special polynomials.
fn for_each_fd_case(mut check: impl FnMut(&str, [&ReferenceInputs; 3])) {
    let mut cases: Vec<(String, Sampler, f64)> = Vec::new();
    for (name, reference) in named_trajectories() {
        cases.push((name.to_string(), Box::new(move |t| reference.sample(t)), 6.0));
    }
    for seed in 1..=8 {
        let poly = random_polynomial(seed);
        cases.push((format!("random polynomial {seed}"), Box::new(move |t| poly.sample(t)), 0.5));
    }
    for (name, poly) in special_polynomials() {
        cases.push((name.to_string(), Box::new(move |t| poly.sample(t)), 0.2));
    }
    for (traj, sample, span) in &cases {
        for (drag_name, drag) in drag_models() {
            for t in sample_times(*span, 23) {
                let [minus, mid, plus] = [t - H, t, t + H].map(|t| ff(&sample(t), &drag));
                check(&format!("{traj}, {drag_name}, t = {t:.4}"), [&minus, &mid, &plus]);
            }
        }
    }
}

/// R_ref^T dR_ref/dt = [w_ref]x (TR (19)), dR/dt by central differences.
#[test]
fn rotation_derivative_matches_w_ref() {
    // The special polynomials are the states they claim to be (with the circle's D).
    let d = DragCoefficients::CIRCLE_ID;
    let specials = special_polynomials();
    let inverted = specials[0].1.flat();
    let alpha = inverted.a + GRAVITY * Vec3::z() + d.dx * inverted.v;
    assert!(alpha.z < 0.0, "z_W . alpha = {}", alpha.z);
    let opposite = specials[1].1.flat();
    let thrust = opposite.a + GRAVITY * Vec3::z();
    let (alpha, beta) = (thrust + d.dx * opposite.v, thrust + d.dy * opposite.v);
    assert!(alpha.dot(&beta) < 0.0, "alpha . beta = {}", alpha.dot(&beta));

    let mut count = 0;
    for_each_fd_case(|what, [minus, mid, plus]| {
        let r_dot = (plus.world_from_body - minus.world_from_body) / (2.0 * H);
        let w_hat = mid.world_from_body.transpose() * r_dot;
        // Skew-symmetric up to the truncation error.
        let sym = (w_hat + w_hat.transpose()).norm();
        let scale = mid.w_body.norm().max(1.0);
        assert!(sym < FD_TOL * scale, "{what}: R^T R' not skew, |sym| = {sym:e}");
        assert_vec_close(&vee(&w_hat), &mid.w_body, FD_TOL, &format!("{what}: w_ref"));
        let w_skew = skew(&mid.w_body);
        assert!((w_hat - w_skew).norm() < 2.0 * FD_TOL * scale, "{what}: [w]x");
        count += 1;
    });
    assert!(count > 500, "only {count} cases");
}

/// dw_ref/dt (body components) by central differences equals w'_ref, TR (103)–(105).
#[test]
fn w_dot_matches_derivative_of_w() {
    for_each_fd_case(|what, [minus, mid, plus]| {
        let fd = (plus.w_body - minus.w_body) / (2.0 * H);
        assert_vec_close(&mid.w_dot_body, &fd, FD_TOL, &format!("{what}: w_dot_ref"));
    });
}

/// dc/dt by central differences equals c', TR (99).
#[test]
fn c_dot_matches_derivative_of_c() {
    for_each_fd_case(|what, [minus, mid, plus]| {
        let fd = (plus.c - minus.c) / (2.0 * H);
        assert_close(mid.c_dot, fd, FD_TOL, &format!("{what}: c_dot"));
    });
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Feed-forward alone tracks (on the controller's own model).
// ---------------------------------------------------------------------------------------------

/// Feed-forward only, drag-aware with the plant's own D and k_h, on the ideal plant, the
/// command refreshed at every physics step (1 kHz), from the exact initial state (as
/// `Flight` flies it): the position error stays under 1 cm over 10 s of the 4 m/s circle.
///
/// Measured 0.12 mm, because `Flight` samples the rate feed-forward in the middle of each
/// hold interval (`ControllerParams::rate_feedforward_midpoint`, on by default). Sampled at
/// the *start*, the command is half a period late on average, an O(dt) bias that open-loop
/// flight integrates to 0.199 m (`feed_forward_sampled_mid_step_tracks_within_1cm`;
/// `feed_forward_error_converges_with_step_size` shows exact first order).
#[test]
fn feed_forward_alone_tracks_on_ideal_plant() {
    let plant = ideal_plant(1000.0);
    let drag = plant_drag(&plant);
    let track = fly(plant, drag, Gains::feed_forward_only(), circle(4.0), 1000.0, 10.0);
    eprintln!("feed_forward_alone_tracks_on_ideal_plant: circle 4 m/s via Flight, 1 kHz, 10 s: {track:?}");
    assert!(
        track.max < 0.01,
        "max |E_p| = {:.4} m over 10 s (want < 0.01 m): is the rate feed-forward still sampled in \
         the middle of each control period, over which the plant holds the command?",
        track.max
    );
}

/// The same flight driven through `Plant` directly, with the feed-forward sampled at the
/// middle of each hold interval (midpoint rule; feedback gains are zero so nothing else
/// changes): under 1 cm over 10 s on the 4 m/s circle and on the lemniscate. Measured
/// 0.16 mm and 0.47 mm. Sampled at the interval start, as `Flight` does with
/// `rate_feedforward_midpoint` off, the same loop drifts to 0.1992 m and 0.2494 m, so the
/// sampling instant is the only difference.
#[test]
fn feed_forward_sampled_mid_step_tracks_within_1cm() {
    let plant = ideal_plant(1000.0);
    let drag = plant_drag(&plant);
    let ff_only = Gains::feed_forward_only();
    for (name, reference) in [("circle 4 m/s", circle(4.0)), ("lemniscate", lemniscate())] {
        let start = fly_sampled(plant.clone(), drag, ff_only, &reference, 1000.0, 10.0, 0.0);
        let mid = fly_sampled(plant.clone(), drag, ff_only, &reference, 1000.0, 10.0, 0.5);
        eprintln!("feed_forward_sampled_mid_step: {name}: at interval start {start:?}, at mid-interval {mid:?}");
        assert!(mid.max < 0.01, "{name}: max |E_p| = {} m", mid.max);
    }
}

/// Halving the step (plant rate loop and control rate together) shrinks the open-loop error
/// of the feed-forward: on the controller's own model only the discretisation is left.
/// Sampled at the interval start (`Flight` with `rate_feedforward_midpoint` off) the error
/// halves exactly (first order: the hold's half-period lag); sampled mid-interval it shrinks at
/// least as fast and is over 100x smaller at every rate.
#[test]
fn feed_forward_error_converges_with_step_size() {
    let rates = [250.0, 500.0, 1000.0, 2000.0];
    for (name, reference) in [("circle 4 m/s", circle(4.0)), ("lemniscate", lemniscate())] {
        let errors = |offset: f64| -> Vec<f64> {
            rates
                .iter()
                .map(|&hz| {
                    let plant = ideal_plant(hz);
                    let drag = plant_drag(&plant);
                    fly_sampled(plant, drag, Gains::feed_forward_only(), &reference, hz, 5.0, offset).max
                })
                .collect()
        };
        let (start, mid) = (errors(0.0), errors(0.5));
        eprintln!("ff_error_converges: {name}: max |E_p| over 5 s at {rates:?} Hz: start {start:?}, mid {mid:?}");
        for pair in start.windows(2) {
            let ratio = pair[1] / pair[0];
            assert!((0.4..0.6).contains(&ratio), "{name}: start-sampled ratio {ratio}: {start:?}");
        }
        for pair in mid.windows(2) {
            assert!(pair[1] < 0.75 * pair[0], "{name}: mid-sampled error did not shrink: {mid:?}");
        }
        for (s, m) in start.iter().zip(&mid) {
            assert!(*m < 0.01 * s, "{name}: mid {m} vs start {s}");
        }
    }
}

/// The same flight (via `Flight`) with a controller that assumes D = 0, the plant keeping its
/// drag: the error grows with speed, 1 < 2 < 4 m/s, in maximum and final error over the 10 s.
/// Over the first second, while the drift is still small, the unmodelled drag acceleration
/// D v makes the error proportional to the speed: each doubling doubles it (within 20 %).
#[test]
fn without_drag_terms_error_grows_with_speed() {
    let plant = ideal_plant(1000.0);
    let speeds = [1.0, 2.0, 4.0];
    let flights = |duration: f64| -> Vec<Tracking> {
        speeds
            .iter()
            .map(|&speed| {
                let reference = circle(speed);
                fly(plant.clone(), DragCoefficients::NONE, Gains::feed_forward_only(), reference, 1000.0, duration)
            })
            .collect()
    };
    let (long, short) = (flights(10.0), flights(1.0));
    eprintln!("without_drag_terms: D = 0 at {speeds:?} m/s: 10 s {long:?}; 1 s {short:?}");
    for pair in long.windows(2) {
        assert!(pair[1].max > pair[0].max, "max error should grow with speed: {long:?}");
        assert!(pair[1].last > pair[0].last, "final error should grow with speed: {long:?}");
    }
    // Even the slowest is far above the drag-aware error.
    assert!(short[0].max > 0.05, "{short:?}");
    for pair in short.windows(2) {
        let ratio = pair[1].max / pair[0].max;
        assert!((1.6..2.4).contains(&ratio), "1 s error ratio per speed doubling {ratio}: {short:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Zero error gives zero feedback.
// ---------------------------------------------------------------------------------------------

/// On the exact reference state the default-gain controller commands the reference: q_des =
/// q_ref (a_des = c z_B,ref when the drag feed-forward is right), w_fb = 0 so w_des = w_ref,
/// w'_des = w'_ref, c_cmd = c_cmd,ref. For the drag-free and the drag-aware controller.
/// Tolerance 1e-9: round-off through the quaternion conversions and gains of order 10.
#[test]
fn zero_initial_error_gives_zero_feedback() {
    let mut flats = Vec::new();
    for reference in [circle(4.0), lemniscate(), circle_heading_rate()] {
        flats.extend(sample_times(6.0, 13).map(|t| reference.sample(t)));
    }
    flats.extend((1..=10).map(|seed| random_polynomial(seed).flat()));
    // Inverted flight: reference and desired attitude both take the heading 180 degrees off.
    flats.push(special_polynomials()[0].1.flat());

    for drag in [DragCoefficients::NONE, DragCoefficients::CIRCLE_ID] {
        let controller =
            Controller::new(ControllerParams { drag, gains: Gains::default(), ..ControllerParams::default() });
        for flat in &flats {
            let (r, est) = on_reference(flat, &drag);
            let out = controller.compute(flat, &est);
            let what = format!("D = {drag:?}, flat = {flat:?}");
            let angle = attitude_angle(&out.q_des, &r.q_world_from_body);
            assert!(angle < 1e-9, "{what}: q_des is {angle:e} rad off q_ref");
            assert_vec_close(&out.command.w_des, &r.w_body, 1e-9, &format!("{what}: w_des"));
            assert_vec_close(&out.command.w_dot_des, &r.w_dot_body, 1e-9, &format!("{what}: w_dot_des"));
            assert_close(out.command.c_cmd, r.c_cmd, 1e-9, &format!("{what}: c_cmd"));
            assert_eq!(out.reference, r, "{what}: reference inputs");
        }
    }
}

/// Zero feedback in a steady, level vertical descent: v = (0, 0, -v_d), a = 0, psi = 0, the
/// circle's D (d_z = 0, so the vehicle hovers level with c = g at any descent speed).
///
/// Past v_d = g / d_x = 18.0 m/s, alpha = g z_W + d_x v points down while beta = g z_W + d_y v
/// still points up, so TR (34)–(36) as written give a level body turned by 180 degrees
/// (x_B = -x_C, y_B = -y_C), and past v_d = g / d_y = 25.4 m/s one upside down with c = -g.
/// The controller's P (33)–(35) give x_B,des = +x_C, so on the exact reference state it would
/// see a 180-degree yaw error and command w_fb = 2 k_yaw = 10 rad/s. The reference inputs pick
/// the axis signs with c >= 0 and y_C . y_B >= 0 (docs/reference-choices.md, Axis signs and
/// heading): at 10, 15, 20, 25 and 30 m/s the reference is level with x_B = x_C and c = g, and
/// q_des = q_ref and w_fb = 0 exactly (measured 0 rad and 0 rad/s).
#[test]
fn zero_feedback_in_fast_vertical_descent() {
    let drag = DragCoefficients::CIRCLE_ID;
    let controller = Controller::new(ControllerParams { drag, gains: Gains::default(), ..ControllerParams::default() });
    let mut failures = Vec::new();
    for descent in [10.0, 15.0, 20.0, 25.0, 30.0] {
        let flat =
            FlatOutput { p: Vec3::new(0.0, 0.0, 50.0), v: Vec3::new(0.0, 0.0, -descent), ..FlatOutput::default() };
        let (r, est) = on_reference(&flat, &drag);
        let out = controller.compute(&flat, &est);
        let angle = attitude_angle(&out.q_des, &r.q_world_from_body);
        let w_fb = out.command.w_des - r.w_body;
        // The level body with c = g is the physical answer (d_z = 0); 1e-12 as in
        // steady_flight_at_5_mps.
        let level = (r.world_from_body.column(2) - Vec3::z()).norm() < 1e-12 && (r.c - GRAVITY).abs() < 1e-12;
        // Zero feedback: 1e-9 as in zero_initial_error_gives_zero_feedback.
        if !level || angle > 1e-9 || w_fb.norm() > 1e-9 {
            failures.push(format!(
                "descent {descent} m/s: c_ref = {:.3}, x_B,ref = {:?}, z_B,ref = {:?}, q_des {angle:.3} rad off q_ref, \
                 w_fb = {:?}",
                r.c,
                r.world_from_body.column(0).into_owned().as_slice(),
                r.world_from_body.column(2).into_owned().as_slice(),
                w_fb.as_slice()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Singular inputs stay finite.
// ---------------------------------------------------------------------------------------------

/// The singular cases of TR §4 and some extremes: every output is finite and the reference
/// rotation is orthonormal, for the reference inputs and for the whole controller.
#[test]
fn singular_inputs_give_finite_outputs() {
    let g = GRAVITY * Vec3::z();
    let base = FlatOutput { p: Vec3::new(0.0, 0.0, 2.0), ..FlatOutput::default() };
    let cases: Vec<(&str, FlatOutput)> = vec![
        ("hover", base),
        ("free fall, v = 0 (alpha = beta = 0)", FlatOutput { a: -g, ..base }),
        (
            "free fall with jerk, snap and heading rate",
            FlatOutput {
                a: -g,
                j: Vec3::new(1.0, -2.0, 0.5),
                s: Vec3::new(-3.0, 1.0, 2.0),
                psi_dot: 0.7,
                psi_ddot: -1.0,
                ..base
            },
        ),
        ("free fall, moving (alpha = d_x v only)", FlatOutput { v: Vec3::new(3.0, -1.0, -4.0), a: -g, ..base }),
        (
            "y_C parallel to alpha: a = (0, 3, -g), psi = 0",
            FlatOutput { a: Vec3::new(0.0, 3.0, -GRAVITY), j: Vec3::new(0.5, 0.2, -0.3), psi_dot: 0.4, ..base },
        ),
        (
            "y_C parallel to alpha, psi = 1.2",
            FlatOutput {
                a: 3.0 * Vec3::new(-(1.2f64).sin(), (1.2f64).cos(), 0.0) - g,
                s: Vec3::new(1.0, 1.0, 1.0),
                psi: 1.2,
                ..base
            },
        ),
        (
            "free fall with vertical jerk (c = 0: A_2 = B_1 C_3 - B_3 C_1 = 0)",
            FlatOutput { a: -g, j: Vec3::new(0.0, 0.0, 1.0), ..base },
        ),
        (
            "v huge (1e6 m/s)",
            FlatOutput {
                v: Vec3::new(1e6, -3e5, 2e5),
                a: Vec3::new(1.0, 2.0, 3.0),
                j: Vec3::new(1.0, 0.0, -1.0),
                psi_dot: 0.1,
                ..base
            },
        ),
        ("v huge, straight down", FlatOutput { v: Vec3::new(0.0, 0.0, -1e6), ..base }),
        ("inverted: a = -2 g z_W", FlatOutput { a: -2.0 * g, ..base }),
        (
            "inverted, moving, with jerk and heading rate",
            FlatOutput {
                v: Vec3::new(2.0, 1.0, 0.5),
                a: Vec3::new(1.0, -0.5, -2.0 * GRAVITY),
                j: Vec3::new(3.0, -1.0, 2.0),
                s: Vec3::new(1.0, 4.0, -2.0),
                psi: 2.0,
                psi_dot: -0.5,
                psi_ddot: 0.3,
                ..base
            },
        ),
        (
            "sideways: thrust axis horizontal along x_C",
            FlatOutput { a: Vec3::new(5.0, 0.0, -GRAVITY), j: Vec3::new(0.0, 1.0, 1.0), psi_dot: 0.5, ..base },
        ),
    ];
    let drags =
        [DragCoefficients::NONE, DragCoefficients::CIRCLE_ID, DragCoefficients { dx: 0.5, dy: 0.5, dz: 0.5, kh: 0.0 }];
    // Estimated axes: regular ones and degenerate ones that defeat the TR (109)/(110)
    // tie-breakers (x_B,est along y_C, zero vectors).
    let est_axes = [
        (Vec3::x(), Vec3::z()),
        (Vec3::y(), Vec3::x()),
        (Vec3::zeros(), Vec3::zeros()),
        (Vec3::new(0.6, 0.0, -0.8), Vec3::new(0.8, 0.0, 0.6)),
    ];
    // Estimates for the whole controller: level, upside down, yawed so that x_B,est = y_W.
    let attitudes = [
        Quat::identity(),
        Quat::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI),
        Quat::from_axis_angle(&Vec3::z_axis(), std::f64::consts::FRAC_PI_2),
    ];

    for (name, flat) in &cases {
        for drag in &drags {
            for (x_est, z_est) in &est_axes {
                let r = reference_inputs(flat, drag, x_est, z_est);
                let what = format!("{name}, D = {drag:?}, est = ({x_est:?}, {z_est:?})");
                assert!(reference_inputs_are_finite(&r), "{what}: {r:?}");
                assert_rotation(&r.world_from_body, &r.q_world_from_body, &what);
            }
            for gains in [Gains::default(), Gains::feed_forward_only()] {
                let controller =
                    Controller::new(ControllerParams { drag: *drag, gains, ..ControllerParams::default() });
                for q in &attitudes {
                    for w in [Vec3::zeros(), Vec3::new(3.0, -2.0, 1.0)] {
                        let est = Estimate { p: flat.p + Vec3::new(0.1, -0.2, 0.05), v: flat.v, q: *q, w };
                        let out = controller.compute(flat, &est);
                        let what = format!("{name}, D = {drag:?}, q = {q:?}, w = {w:?}");
                        assert!(control_output_is_finite(&out), "{what}: {out:?}");
                        let r_des = out.q_des.to_rotation_matrix().into_inner();
                        assert_rotation(&r_des, &out.q_des, &format!("{what}: q_des"));
                    }
                }
            }
        }
    }

    // The documented outcome of the ballistic case: rates and accelerations set to zero.
    let r = ff(&cases[1].1, &DragCoefficients::CIRCLE_ID);
    assert_eq!((r.w_body, r.w_dot_body), (Vec3::zeros(), Vec3::zeros()));
    // Inverted flight keeps the continuous solution: heading 180 degrees off (TR §4).
    let r = ff(&cases[9].1, &DragCoefficients::NONE);
    assert_vec_close(&r.world_from_body.column(2).into_owned(), &-Vec3::z(), 1e-12, "z_B");
    assert_vec_close(&r.world_from_body.column(0).into_owned(), &-Vec3::x(), 1e-12, "x_B");
}

// ---------------------------------------------------------------------------------------------
// docs/checks.md, Sign of the drag feed-forward.
// ---------------------------------------------------------------------------------------------

/// A widely copied re-implementation added a_rd with the wrong sign, hidden when D defaults to
/// zero (docs/checks.md, Sign of the drag feed-forward). Here D != 0 everywhere.
///
/// 1. At v = (5, 0, 0) on the exact reference state, a_des = a_ref + R D R^T v + g z_W with
///    R computed by hand (x_B along (g, 0, -d_x v), y_B = y_W): P (31) with
///    a_rd = -R D R^T v. The wrong sign is 2 |R D R^T v| = 5.2 m/s^2 away.
/// 2. Along the circle and the lemniscate, a_des on the reference state equals c z_B,ref: the
///    thrust the model needs, P (2).
/// 3. Closed loop with the default gains on the ideal plant (D != 0): the drag-aware
///    controller tracks the 4 m/s circle at least 5x better in RMS than the drag-free one.
#[test]
fn drag_feed_forward_sign_regression() {
    let d = DragCoefficients::CIRCLE_ID;
    let controller =
        Controller::new(ControllerParams { drag: d, gains: Gains::default(), ..ControllerParams::default() });

    // 1. Hand-computed steady flight.
    let speed = 5.0;
    let flat = FlatOutput { p: Vec3::new(0.0, 0.0, 2.0), v: Vec3::new(speed, 0.0, 0.0), ..FlatOutput::default() };
    let x_b = Vec3::new(GRAVITY, 0.0, -d.dx * speed).normalize();
    let y_b = Vec3::y();
    let z_b = x_b.cross(&y_b);
    let r_hand = Mat3::from_columns(&[x_b, y_b, z_b]);
    let drag_acc = r_hand * d.matrix() * r_hand.transpose() * flat.v;
    assert!(drag_acc.norm() > 2.0, "the drag term must matter: {drag_acc:?}");
    let expected = flat.a + drag_acc + GRAVITY * Vec3::z();
    let (_, est) = on_reference(&flat, &d);
    let out = controller.compute(&flat, &est);
    // Round-off of a few products of O(10) numbers.
    assert_vec_close(&out.a_des, &expected, 1e-12, "a_des at v = (5, 0, 0)");
    let wrong_sign = flat.a - drag_acc + GRAVITY * Vec3::z();
    assert!((out.a_des - wrong_sign).norm() > 5.0);

    // 2. a_des = c z_B,ref on the reference state, along trajectories.
    for reference in [circle(4.0), lemniscate()] {
        for t in sample_times(6.0, 31) {
            let flat = reference.sample(t);
            let (r, est) = on_reference(&flat, &d);
            let out = controller.compute(&flat, &est);
            let thrust = r.c * r.world_from_body.column(2).into_owned();
            assert_vec_close(&out.a_des, &thrust, 1e-12, &format!("a_des at t = {t:.3}"));
        }
    }

    // 3. Closed loop on the ideal plant: 10 s of the 4 m/s circle, controller at 1 kHz.
    let plant = ideal_plant(1000.0);
    let aware = fly(plant.clone(), plant_drag(&plant), Gains::default(), circle(4.0), 1000.0, 10.0);
    let unaware = fly(plant, DragCoefficients::NONE, Gains::default(), circle(4.0), 1000.0, 10.0);
    eprintln!("regression: drag-aware {aware:?}, drag-free {unaware:?}");
    assert!(unaware.rms > 5.0 * aware.rms, "RMS |E_p|: drag-aware {} m vs drag-free {} m", aware.rms, unaware.rms);
}
