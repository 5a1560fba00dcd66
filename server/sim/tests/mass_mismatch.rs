//! The mass the controller believes against the mass the vehicle has (`[controller] mass`,
//! `env.randomize.mass_scale`): the on-board thrust mapping turns the mass-normalised command
//! into newtons with the believed mass, so a wrong belief is a thrust error the position loop
//! must reject, and a randomised mass changes the flight.

use std::sync::Arc;

use quadzen_sim::control::RateCommand;
use quadzen_sim::env::TrackEnv;
use quadzen_sim::frames::{GRAVITY, Quat, Vec3};
use quadzen_sim::plant::{Actuation, DragModel, Plant, PlantParams, State};
use quadzen_sim::{fly, scenario::Scenario};

/// Default vertical position gain k_p,z, 1/s^2 (`Gains::default`).
const KP_Z: f64 = 15.0;

/// Hover at 2 m on `preset` with the controller's `[controller]` lines `controller`; no wind,
/// noise or latency, so the steady state is the mass mismatch alone.
fn hover(preset: &str, controller: &str, extra: &str) -> Arc<Scenario> {
    let text = format!(
        "name = \"m\"\n[episode]\nduration = 6.0\nwarmup = 4.0\n[plant]\npreset = \"{preset}\"\n\
         [controller]\nvariant = \"no-drag\"\n{controller}\n[trajectory]\nkind = \"hover\"\n\
         position = [0.0, 0.0, 2.0]\n{extra}"
    );
    Arc::new(Scenario::from_toml(&text, "test").unwrap_or_else(|e| panic!("{e}")))
}

/// Mean altitude error z - z_ref over the measured part of the flight, m.
fn mean_altitude_error(s: &Scenario) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    let report = fly(s, |rec, measured| {
        if measured {
            sum += rec.p.z - rec.p_ref.z;
            n += 1;
        }
    });
    assert_eq!(report.crash, None);
    sum / n as f64
}

/// A vehicle at rest, level, commanded c_cmd = g by a controller that believes `believed`
/// times the true mass, accelerates vertically at g (believed - 1): the rotors make
/// `believed m c_cmd` newtons for a body of m.
#[test]
fn a_command_makes_the_believed_mass_times_c_in_newtons() {
    for actuation in [Actuation::Ideal, Actuation::Rotors] {
        let params = PlantParams { actuation, drag_model: DragModel::Constant, ..PlantParams::ideal() };
        let mass = params.vehicle.mass;
        for believed in [0.8, 1.0, 1.25] {
            let mut plant = Plant::new(params.clone());
            plant.set_model_mass(believed * mass);
            let cmd = RateCommand { c_cmd: GRAVITY, w_des: Vec3::zeros(), w_dot_des: Vec3::zeros() };
            let f = believed * mass * GRAVITY / 4.0;
            let state = State {
                p: Vec3::new(0.0, 0.0, 2.0),
                v: Vec3::zeros(),
                q: Quat::identity(),
                w: Vec3::zeros(),
                rotor_thrust: [f; 4],
            };
            plant.reset(state, 0.0, cmd, 3);
            plant.send(cmd);
            let dt = 1e-3;
            plant.physics_step(dt);
            let a_z = plant.state().v.z / dt;
            let want = GRAVITY * (believed - 1.0);
            assert!((a_z - want).abs() < 1e-9, "{actuation:?}, believed {believed}: a_z {a_z}, want {want}");
            assert!((plant.collective_thrust() - believed * GRAVITY).abs() < 1e-9);
        }
    }
}

/// The position loop has no integrator, so a controller that believes the vehicle lighter by
/// a factor 1/1.1 hovers low by g (1.1 - 1) / k_p,z = 6.5 cm, on both plants; believing the
/// true mass it hovers on the reference.
#[test]
fn a_lighter_belief_hovers_low_by_g_times_the_mismatch_over_kp() {
    for preset in ["ideal", "realistic"] {
        let exact = mean_altitude_error(&hover(preset, "", ""));
        assert!(exact.abs() < 1e-3, "{preset}: believing the true mass, altitude error {exact} m");
        let m = PlantParams::ideal().vehicle.mass;
        let s = hover(preset, &format!("mass = {}", m / 1.1), "");
        let sag = mean_altitude_error(&s);
        let want = -GRAVITY * 0.1 / KP_Z;
        assert!((sag - want).abs() < 0.05 * want.abs(), "{preset}: altitude error {sag} m, want {want} m");
    }
}

/// The same mismatch from `env.randomize.mass_scale`: the env draws a lighter or heavier
/// vehicle and reports its mass, and the controller still believes the scenario's, so the
/// vehicle hovers off the reference by g (1 - scale) / k_p,z (13 cm high at 0.8, 16 cm low at
/// 1.25).
#[test]
fn randomised_mass_is_a_mismatch_the_controller_must_reject() {
    let altitude_error = |scale: f64| {
        let s = hover("realistic", "", &format!("[env.randomize]\nmass_scale = [{scale}, {scale}]"));
        let mut env = TrackEnv::new(s, 0);
        let mut obs = vec![0.0; env.observation_len()];
        let info = env.reset(Some(1), &mut obs);
        let (mut sum, mut n) = (0.0, 0);
        while !env.done() {
            let r = env.step(&[0.0; 4], &mut obs);
            assert_eq!(r.info.crash, 0, "mass scale {scale} crashed");
            if env.flight().time() > 4.0 {
                sum += env.flight().plant().state().p.z - 2.0;
                n += 1;
            }
        }
        (info, sum / n as f64)
    };
    let m = PlantParams::realistic().vehicle.mass;
    for scale in [0.8, 1.25] {
        let (info, err) = altitude_error(scale);
        assert!((info.privileged[0] as f64 - scale * m).abs() < 1e-6, "reported mass {}", info.privileged[0]);
        // Rotor-speed drag, scaled as `scaling_the_mass_keeps_the_rotors_and_the_drag_forces` says.
        let d_x = PlantParams::realistic().drag[0] / scale.sqrt();
        assert!((info.privileged[1] as f64 - d_x).abs() < 1e-6, "reported d_x {}", info.privileged[1]);
        // The command is g (1 - e k_p / g) for a body that feels it scaled by 1 / scale.
        let want = GRAVITY * (1.0 - scale) / KP_Z;
        assert!((err - want).abs() < 0.1 * want.abs(), "mass scale {scale}: altitude error {err} m, want {want} m");
    }
}

/// A heavier vehicle has the same rotors and the same air: its thrust limit in newtons and
/// its drag forces stay, so its mass-normalised limits, D and k_h shrink.
#[test]
fn scaling_the_mass_keeps_the_rotors_and_the_drag_forces() {
    for base in [PlantParams::ideal(), PlantParams::realistic()] {
        let k = 1.5;
        let mut heavy = base.clone();
        heavy.scale_mass(k);
        assert!((heavy.vehicle.mass - k * base.vehicle.mass).abs() < 1e-12);
        assert!((heavy.vehicle.rotor_thrust_max() - base.vehicle.rotor_thrust_max()).abs() < 1e-12);
        assert!((heavy.vehicle.collective_max() - base.vehicle.collective_max() / k).abs() < 1e-9);
        assert!((heavy.kh - base.kh / k).abs() < 1e-12);
        // Constant drag: the force D m v stays. Rotor-speed drag is given at hover, where the
        // rotors of the heavier vehicle turn sqrt(k) faster: D m / sqrt(f_hover) stays.
        let per_mass = match base.drag_model {
            DragModel::Constant => 1.0 / k,
            DragModel::RotorSpeed => 1.0 / k.sqrt(),
        };
        for i in 0..3 {
            assert!((heavy.drag[i] - base.drag[i] * per_mass).abs() < 1e-12, "{:?} d[{i}]", base.drag_model);
        }
    }
}
