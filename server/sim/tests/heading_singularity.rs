//! Loops through the heading singularity of TR (34) (docs/checks.md#heading-singularity).
//!
//! A loop flown fast enough to go inverted turns the thrust axis z_B through a whole turn. When
//! the heading puts y_C in the loop's plane, z_B passes through or near +-y_C, where
//! `||y_C x z_B||` vanishes and the exact yaw rate of TR (68) grows as its inverse: 27 rad/s
//! passing 5.6 deg away on a 5 m/s loop, and without bound through it. Before the heading band
//! (docs/reference-choices.md#heading-singularity) and the tilt-prioritised attitude feedback
//! (docs/reference-choices.md#attitude-feedback), three flights of the first test below
//! crashed (the 6 m/s vertical loop with the heading turning at +-0.5 rad/s after 3.5 s,
//! commanding 57 rad/s; the 7 m/s one with psi = pi/2 in its fourth loop) and 23 commanded
//! more than the gyro's range, up to 175 rad/s.
//!
//! The bound on the commanded body rates is the gyro's: 2000 deg/s (34.9 rad/s) is the full
//! scale of the MPU-6000 on racers like the paper's and the highest rate Betaflight accepts, so
//! a flight controller can neither measure nor track a command above it.

use quadzen_sim::control::{DragCoefficients, HEADING_BAND, reference_inputs};
use quadzen_sim::frames::{GRAVITY, Vec3};
use quadzen_sim::scenario::Scenario;
use quadzen_sim::trajectory::FlatOutput;

/// 2000 deg/s, rad/s: see the file header.
const GYRO_FULL_SCALE: f64 = 2000.0 * std::f64::consts::PI / 180.0;

/// The plant of `scenarios/circle.toml`: rotor drag growing with rotor speed, rotors with
/// motor lag, the 1 kHz rate loop and mixer, gyroscopic torque.
const REALISTIC: &str = r#"[plant]
preset = "realistic"
drag_model = "rotor_speed"
drag = { dx = 0.468, dy = 0.332, dz = 0.0, kh = 0.009 }
actuation = "rotors"
motor_lag = true
gyroscopic = true
"#;

/// The controller's model exactly: the commanded rates are flown as commanded.
const IDEAL: &str = "[plant]\npreset = \"ideal\"\n";

#[derive(Debug, Clone, Copy)]
enum LoopPlane {
    /// `plane = "vertical_xz"`, the audited loop's.
    Vertical,
    /// The horizontal plane turned by `tilt` about the horizontal axis at `axis` (rad).
    Tilted { tilt: f64, axis: f64 },
}

#[derive(Debug, Clone, Copy)]
enum HeadingLaw {
    Constant(f64),
    Rate(f64),
}

#[derive(Debug, Clone, Copy)]
enum Variant {
    DragAware,
    NoDrag,
}

/// A loop of radius 2 m centred 4 m up, flown `loops` times at `speed`.
fn loop_scenario(
    plant: &str,
    variant: Variant,
    plane: LoopPlane,
    speed: f64,
    heading: HeadingLaw,
    loops: u32,
) -> Scenario {
    let plane = match plane {
        LoopPlane::Vertical => "plane = \"vertical_xz\"".to_string(),
        LoopPlane::Tilted { tilt, axis } => format!("tilt = {tilt:?}\ntilt_axis = {axis:?}"),
    };
    let heading = match heading {
        HeadingLaw::Constant(psi) => format!("kind = \"constant\"\npsi = {psi:?}"),
        HeadingLaw::Rate(rate) => format!("kind = \"rate\"\nrate = {rate:?}"),
    };
    let variant = match variant {
        Variant::DragAware => "drag-aware",
        Variant::NoDrag => "no-drag",
    };
    let text = format!(
        r#"name = "loop"
[episode]
loops = {loops}
{plant}
[controller]
variant = "{variant}"
rate_hz = 55.0
drag = {{ dx = 0.544, dy = 0.386, dz = 0.0, kh = 0.009 }}
[trajectory]
kind = "circle"
center = [0.0, 0.0, 4.0]
radius = 2.0
speed = {speed:?}
{plane}
[heading]
{heading}
"#
    );
    Scenario::from_toml(&text, "loop").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// What one flight showed.
#[derive(Debug)]
struct Flown {
    crashed: bool,
    /// The largest commanded |w_des|, rad/s.
    max_rate: f64,
    /// The largest |E_p|, m.
    max_error: f64,
    /// The largest feed-forward yaw rate as a share of the band's bound
    /// `(|psi'| + |w_y|) / s_0` (at most 1).
    max_twist_share: f64,
}

fn fly(s: &Scenario) -> Flown {
    let mut flight = s.flight();
    let mut out = Flown { crashed: false, max_rate: 0.0, max_error: 0.0, max_twist_share: 0.0 };
    for _ in 0..s.total_steps() {
        let flat = flight.reference_now();
        let (_, control) = flight.observe();
        let w = control.reference.w_body;
        let bound = (flat.psi_dot.abs() + w.y.abs()) / HEADING_BAND;
        out.max_twist_share = out.max_twist_share.max(w.z.abs() / bound.max(1e-12));
        out.max_rate = out.max_rate.max(control.command.w_des.norm());
        let rec = flight.apply(control.command);
        out.max_error = out.max_error.max(rec.e_p);
        if flight.crashed().is_some() {
            out.crashed = true;
            break;
        }
    }
    out
}

/// Flies every combination for `loops` loops and returns one line per flight that broke a
/// bound; prints the whole table.
fn fly_all(
    plant: &str,
    loops: u32,
    planes: &[LoopPlane],
    speeds: &[f64],
    headings: &[HeadingLaw],
    max_error: impl Fn(Variant, f64) -> f64,
) -> Vec<String> {
    let mut broken = Vec::new();
    for &variant in &[Variant::DragAware, Variant::NoDrag] {
        for &plane in planes {
            for &speed in speeds {
                for &heading in headings {
                    let flown = fly(&loop_scenario(plant, variant, plane, speed, heading, loops));
                    let what = format!("{variant:?}, {plane:?}, {speed} m/s, {heading:?}");
                    eprintln!(
                        "{what}: max |w_des| {:.1} rad/s, max |E_p| {:.3} m, twist share {:.3}{}",
                        flown.max_rate,
                        flown.max_error,
                        flown.max_twist_share,
                        if flown.crashed { ", CRASHED" } else { "" }
                    );
                    let limit = max_error(variant, speed);
                    if flown.crashed
                        || flown.max_rate > GYRO_FULL_SCALE
                        || flown.max_error > limit
                        || flown.max_twist_share > 1.0 + 1e-9
                    {
                        broken.push(format!("{what}: {flown:?} (|E_p| limit {limit:.3} m)"));
                    }
                }
            }
        }
    }
    broken
}

const HEADINGS: [HeadingLaw; 6] = [
    HeadingLaw::Constant(0.0),
    HeadingLaw::Constant(std::f64::consts::FRAC_PI_2),
    HeadingLaw::Rate(0.5),
    HeadingLaw::Rate(-0.5),
    HeadingLaw::Rate(1.0),
    HeadingLaw::Rate(-1.0),
];

/// On the realistic plant, four loops of a vertical and two tilted 2 m circles at 3, 6 and
/// 7 m/s, with the heading fixed along the loop's plane, fixed across it (psi = pi/2: through
/// the singularity on the vertical loop) and turning at +-0.5 and +-1 rad/s, under both
/// controllers: no crash, every command within the gyro's range, the feed-forward within the
/// heading band's bound, and a bounded error.
///
/// 3 m/s never goes inverted (v^2 / r < g); 6 and 7 m/s do, with 8 and 15 m/s^2 of thrust
/// left at the top. The error bound is what the drag the controller does not cancel gives
/// against k_p = 10 1/s^2: `d_x v / k_p` is 0.054 v m for the drag-unaware controller, of
/// which the drag-aware one leaves about half, as the realistic drag grows with the rotor
/// speed (docs/plant.md); each with half as much again for the loop's dynamics.
///
/// 4 to 5 m/s are not here: there the top of a 2 m loop is within 3 m/s^2 of free fall, and
/// with the rotors at 5 % thrust and 33 ms motors the torque the loop needs is not available
/// for any heading but one along the loop's plane (docs/reference-choices.md#heading-singularity).
#[test]
fn vertical_and_tilted_loops_fly_through_the_heading_singularity() {
    let planes = [
        LoopPlane::Vertical,
        LoopPlane::Tilted { tilt: 60f64.to_radians(), axis: 0.0 },
        LoopPlane::Tilted { tilt: 45f64.to_radians(), axis: 30f64.to_radians() },
    ];
    let max_error = |variant, speed: f64| {
        let unaware = 1.5 * DragCoefficients::CIRCLE_ID.dx * speed / 10.0;
        match variant {
            Variant::NoDrag => unaware,
            Variant::DragAware => 0.5 * unaware,
        }
    };
    let broken = fly_all(REALISTIC, 4, &planes, &[3.0, 6.0, 7.0], &HEADINGS, max_error);
    assert!(broken.is_empty(), "{} flights broke a bound:\n{}", broken.len(), broken.join("\n"));
}

/// The audited loop, 2 m at 5 m/s, eight loops (20 s), on the ideal plant, which flies what it
/// is commanded: the commands stay within the gyro's range and the loop is tracked to a few
/// centimetres (drag-aware) or to what the uncancelled drag gives (drag-unaware, see above).
/// Before the fix the feed-forward's yaw rate reached up to 34 times the band's bound, and the
/// heading turning at 1 rad/s commanded 46 rad/s (drag-aware) and 54 rad/s (drag-unaware).
#[test]
fn the_audited_5_mps_vertical_loop_commands_rates_within_the_gyro_range() {
    let max_error = |variant, speed: f64| match variant {
        Variant::DragAware => 0.05,
        Variant::NoDrag => 1.5 * DragCoefficients::CIRCLE_ID.dx * speed / 10.0,
    };
    let broken = fly_all(IDEAL, 8, &[LoopPlane::Vertical], &[5.0], &HEADINGS, max_error);
    assert!(broken.is_empty(), "{} flights broke a bound:\n{}", broken.len(), broken.join("\n"));
}

/// A state whose thrust axis is `delta` (rad) from y_C (psi = pi/2, y_C = -x_W), turning
/// through it: alpha = 8 m/s^2 along the axis, jerk across it, heading rate 0.5 rad/s, v = 0.
fn near_the_singularity(delta: f64, approach: Vec3) -> FlatOutput {
    let y_c = -Vec3::x();
    let axis = y_c * delta.cos() + approach * delta.sin();
    FlatOutput {
        p: Vec3::new(0.0, 0.0, 4.0),
        a: 8.0 * axis - GRAVITY * Vec3::z(),
        j: 30.0 * approach.cross(&y_c) + 5.0 * approach,
        s: Vec3::new(2.0, -3.0, 1.0),
        psi: std::f64::consts::FRAC_PI_2,
        psi_dot: 0.5,
        psi_ddot: 0.2,
        ..FlatOutput::default()
    }
}

/// Without drag the body rates have a closed form: `w_x = -y_B . j / c`, `w_y = x_B . j / c`
/// (TR (63)-(64)) and the heading row TR (65) `w_z = (psi' x_C . x_B + w_y y_C . z_B) / C_3`.
/// Outside the band C_3 = ||y_C x z_B|| exactly; inside it is held at s_0, which bounds
/// `|w_z| <= (|psi'| + |w_y|) / s_0`. Tilt rates are exact everywhere, and the rates are
/// continuous across the edge of the band.
#[test]
fn feed_forward_keeps_tr_65_outside_the_heading_band_and_bounds_the_twist_inside() {
    let edge = HEADING_BAND.asin();
    let deltas = [0.0, 1e-6, 1e-3, 0.02, 0.1, 0.3, edge - 1e-9, edge + 1e-9, 0.4, 0.8, 1.3];
    for approach in [Vec3::z(), Vec3::y(), Vec3::new(0.0, 0.6, -0.8)] {
        let mut previous: Option<(f64, Vec3)> = None;
        for delta in deltas {
            let flat = near_the_singularity(delta, approach);
            let r = reference_inputs(&flat, &DragCoefficients::NONE, &Vec3::x(), &Vec3::z());
            let [x_b, y_b, z_b] = [0, 1, 2].map(|i| r.world_from_body.column(i).into_owned());
            let (x_c, y_c) = (Vec3::y(), -Vec3::x());
            let w = r.w_body;
            let what = format!("approach {approach:?}, delta {delta}: w {w:?}");
            assert!((w.x - -y_b.dot(&flat.j) / r.c).abs() < 1e-12 * (1.0 + w.x.abs()), "{what}");
            assert!((w.y - x_b.dot(&flat.j) / r.c).abs() < 1e-12 * (1.0 + w.y.abs()), "{what}");
            let c3 = y_c.cross(&z_b).norm();
            let c3_used = c3.max(HEADING_BAND);
            if c3 > 1e-3 {
                let exact = (flat.psi_dot * x_c.dot(&x_b) + w.y * y_c.dot(&z_b)) / c3_used;
                assert!((w.z - exact).abs() < 1e-12 * (1.0 + exact.abs()), "{what}: TR (65) gives {exact}");
            }
            let bound = (flat.psi_dot.abs() + w.y.abs()) / HEADING_BAND;
            assert!(w.z.abs() <= bound * (1.0 + 1e-12), "{what}: |w_z| above {bound}");
            assert!(r.w_dot_body.iter().all(|x| x.is_finite()), "{what}: {:?}", r.w_dot_body);
            if let Some((d0, w0)) = previous.filter(|(d0, _)| delta - d0 < 1e-8) {
                assert!((w - w0).norm() < 1e-6, "{what}: jumps at the edge of the band from {w0:?} ({d0})");
            }
            previous = Some((delta, w));
        }
    }
}
