//! Flies a 2 m loop with a chosen heading on the realistic plant and prints, every control
//! step, what decides whether it gets through the heading singularity of TR (34)
//! (docs/reference-choices.md, Heading singularity).
//!
//! `cargo run --release -p quadzen-sim --example heading_loop -- SPEED HEADING VARIANT [PLANE]`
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
