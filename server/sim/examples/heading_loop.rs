//! Flies a 2 m loop with a chosen heading on the realistic plant and prints, every control
//! step, what decides whether it gets through the heading singularity of TR (34)
//! (docs/reference-choices.md, Heading singularity).
//!
//! `cargo run --release -p quadzen-sim --example heading_loop -- SPEED HEADING VARIANT [PLANE]`
//!
//! or, for the whole family of docs/plant.md#vertical-loops (2 m at 5 m/s, x-z and y-z, the
//! heading turning at 0, +-0.5, +-1 rad/s or held at constant oblique headings, one warm-up
//! loop and five measured ones, both controllers) as a markdown table:
//!
//! `cargo run --release -p quadzen-sim --example heading_loop -- family`
//!
//! - SPEED in m/s;
//! - HEADING a heading rate in rad/s, or `cPSI` for the constant heading PSI (rad);
//! - VARIANT `drag-aware` or `no-drag`;
//! - PLANE `vertical_xz` (default), `vertical_yz`, or `tilt:ANGLE[:AXIS]` (rad).
//!
//! The environment variable PLANT replaces the `[plant]` table (and may add a `[vehicle]`
//! table after it), e.g. `PLANT=$'[plant]\npreset = "ideal"'`.
//!
//! Columns: time (s); psi (rad); the sign of z_W . alpha (-1 inverted); |y_C x alpha| / |alpha|
//! (0 at the singularity); the angle between the estimated and desired z_B and the yaw part of
//! their difference (deg); |w_ref| and its z component in the reference body frame; |w_des|
//! and its z component; |w| (rad/s); c_cmd (m/s^2); |E_p| (m); the smallest rotor thrust (N);
//! the reference thrust c (m/s^2); and the roll or pitch torque, then the yaw torque, that the
//! feed-forward needs, as a share of what the rotors give at that thrust above idle.

use quadzen_sim::frames::{GRAVITY, Vec3};
use quadzen_sim::scenario::Scenario;

const REALISTIC: &str = "[plant]\npreset = \"realistic\"\ndrag_model = \"rotor_speed\"\n\
                         drag = { dx = 0.468, dy = 0.332, dz = 0.0, kh = 0.009 }\n\
                         actuation = \"rotors\"\nmotor_lag = true\ngyroscopic = true";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("family") {
        return family();
    }
    let speed: f64 = args.first().map_or(Ok(5.0), |s| s.parse())?;
    let heading = match args.get(1).map(String::as_str) {
        Some(a) if a.starts_with('c') => format!("kind = \"constant\"\npsi = {:?}", a[1..].parse::<f64>()?),
        Some(a) => format!("kind = \"rate\"\nrate = {:?}", a.parse::<f64>()?),
        None => "kind = \"rate\"\nrate = 0.5".to_string(),
    };
    let variant = args.get(2).map_or("drag-aware", String::as_str);
    let plane = match args.get(3).map(String::as_str) {
        None => "plane = \"vertical_xz\"".to_string(),
        Some(p) if p.starts_with("tilt:") => {
            let mut parts = p["tilt:".len()..].split(':');
            let tilt: f64 = parts.next().unwrap_or("0").parse()?;
            let axis: f64 = parts.next().unwrap_or("0").parse()?;
            format!("tilt = {tilt:?}\ntilt_axis = {axis:?}")
        }
        Some(p) => format!("plane = \"{p}\""),
    };
    let plant = std::env::var("PLANT").unwrap_or_else(|_| REALISTIC.to_string());
    let text = format!(
        r#"name = "heading_loop"
[episode]
duration = 20.0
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
    let s = Scenario::from_toml(&text, "heading_loop")?;
    let drag = s.controller().drag;
    let vehicle = &s.plant().vehicle;
    let inertia = Vec3::from(vehicle.inertia);
    let mut flight = s.flight();
    println!(
        "t psi zWa ycxa tilt_err yaw_err |w_ref| w_ref_z |w_des| w_des_z |w| c_cmd e_p f_min c_ref rp_use yaw_use"
    );
    for _ in 0..s.total_steps() {
        let flat = flight.reference_now();
        let (est, out) = flight.observe();
        let alpha = flat.a + GRAVITY * Vec3::z() + drag.dx * flat.v; // TR (38)
        let y_c = Vec3::new(-flat.psi.sin(), flat.psi.cos(), 0.0); // P (10)
        let r_est = est.q.to_rotation_matrix().into_inner();
        let r_des = out.q_des.to_rotation_matrix().into_inner();
        let tilt_err = r_est.column(2).dot(&r_des.column(2)).clamp(-1.0, 1.0).acos();
        let q_e = est.q.inverse() * out.q_des;
        let yaw_err = 2.0 * (q_e.k * q_e.w.signum()).atan2(q_e.w.abs()); // the shorter way
        let w_ref = out.reference.w_body;
        // J w' + w x J w against l (m c - 4 f_min) and kappa (m c - 4 f_min).
        let tau = inertia.component_mul(&out.reference.w_dot_body) + w_ref.cross(&inertia.component_mul(&w_ref));
        let spare = (vehicle.mass * out.reference.c - 4.0 * vehicle.rotor_thrust_min).max(1e-9);
        let rp_use = (tau.x / (vehicle.arm_y * spare)).abs().max((tau.y / (vehicle.arm_x * spare)).abs());
        let yaw_use = (tau.z / (vehicle.yaw_moment_ratio * spare)).abs();
        let rec = flight.apply(out.command);
        let f_min = rec.rotor_thrust.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "{:.3} {:.3} {:+.0} {:.3} {:.1} {:.1} {:.2} {:+.2} {:.2} {:+.2} {:.2} {:.2} {:.3} {:.3} {:.2} {:.2} {:.2}",
            rec.t,
            flat.psi,
            alpha.z.signum(),
            y_c.cross(&alpha).norm() / alpha.norm(),
            tilt_err.to_degrees(),
            yaw_err.to_degrees(),
            w_ref.norm(),
            w_ref.z,
            out.command.w_des.norm(),
            out.command.w_des.z,
            rec.w.norm(),
            out.command.c_cmd,
            rec.e_p,
            f_min,
            out.reference.c,
            rp_use,
            yaw_use
        );
        if let Some(crash) = flight.crashed() {
            println!("# crashed: {crash} at t = {:.3} s", flight.time());
            break;
        }
    }
    Ok(())
}

/// The headings of the family: turning at these rates (rad/s), or held at these angles (rad):
/// along the x-z loop's plane (0), across it (pi/2), and oblique.
const FAMILY_RATES: [f64; 5] = [0.0, 0.5, -0.5, 1.0, -1.0];
const FAMILY_CONSTANT: [f64; 4] = [0.4, std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_2, 2.5];

/// One family member's scenario: `scenarios/circle.toml`'s settings on a 2 m loop at 5 m/s
/// centred 4 m up, one warm-up loop and five measured ones.
fn family_scenario(
    plant: &str,
    variant: &str,
    plane: &str,
    heading: &str,
) -> Result<Scenario, Box<dyn std::error::Error>> {
    let text = format!(
        r#"name = "loop"
[episode]
loops = 5
warmup_loops = 1
{plant}
[controller]
variant = "{variant}"
rate_hz = 55.0
drag = {{ dx = 0.544, dy = 0.386, dz = 0.0, kh = 0.009 }}
[trajectory]
kind = "circle"
center = [0.0, 0.0, 4.0]
radius = 2.0
speed = 5.0
plane = "{plane}"
[heading]
{heading}
"#
    );
    Ok(Scenario::from_toml(&text, "heading_loop family")?)
}

/// E_a and max |E_p| in cm, or the loop it crashed in (0 is the warm-up).
fn family_cell(s: &Scenario) -> (Option<f64>, String) {
    let period = 2.0 * std::f64::consts::PI * 2.0 / 5.0;
    let mut last_t = 0.0;
    let report = quadzen_sim::fly(s, |rec, _| last_t = rec.t);
    match (report.crash, report.e_a()) {
        (None, Some(e_a)) => {
            let max = report.tracking.max;
            (Some(e_a), format!("{:.1} ({:.1})", 100.0 * e_a, 100.0 * max))
        }
        (crash, _) => (
            None,
            format!("crash in loop {} ({})", (last_t / period).floor(), crash.map_or("-".into(), |c| c.to_string())),
        ),
    }
}

fn family() -> Result<(), Box<dyn std::error::Error>> {
    let plant = std::env::var("PLANT").unwrap_or_else(|_| REALISTIC.to_string());
    let headings: Vec<(String, String)> = FAMILY_RATES
        .iter()
        .map(|r| (format!("psi' = {r:+}"), format!("kind = \"rate\"\nrate = {r:?}")))
        .chain(FAMILY_CONSTANT.iter().map(|c| (format!("psi = {c:.3}"), format!("kind = \"constant\"\npsi = {c:?}"))))
        .collect();
    println!("| plane | heading | drag-aware E_a (max \\|E_p\\|), cm | drag-unaware E_a (max \\|E_p\\|), cm |");
    println!("|---|---|---|---|");
    let (mut flights, mut crashes, mut worse) = (0, 0, 0);
    for plane in ["vertical_xz", "vertical_yz"] {
        for (label, heading) in &headings {
            let (aware, aware_text) = family_cell(&family_scenario(&plant, "drag-aware", plane, heading)?);
            let (unaware, unaware_text) = family_cell(&family_scenario(&plant, "no-drag", plane, heading)?);
            flights += 2;
            crashes += usize::from(aware.is_none()) + usize::from(unaware.is_none());
            if let (Some(a), Some(u)) = (aware, unaware) {
                worse += usize::from(a > u);
            }
            println!("| {plane} | {label} | {aware_text} | {unaware_text} |");
        }
    }
    println!();
    println!("{crashes} of {flights} flights crashed; drag-aware above drag-unaware in {worse} of the rows both flew");
    Ok(())
}
