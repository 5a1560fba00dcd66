//! Effect (h), the thrust error, within the rotors' limits (docs/plant.md, effect (h)): a
//! thrust-coefficient error scales what a rotor produces for its command, and no rotor gives
//! more than its maximum f_max (its top speed) or less than idle, f_min, whatever the error.

mod common;

use quadzen_sim::control::{DragCoefficients, RateCommand};
use quadzen_sim::frames::{GRAVITY, Quat, Vec3};
use quadzen_sim::plant::{Plant, PlantParams, State};
use quadzen_sim::scenario::ControllerVariant;

/// The realistic plant without motor lag (the rotors produce their thrust within one physics
/// step) and with thrust error `e`, level at rest with `cmd` in effect.
fn plant(e: f64, cmd: RateCommand) -> Plant {
    let params = PlantParams { thrust_error: e, motor_lag: false, ..PlantParams::realistic() };
    let hover = params.vehicle.mass * GRAVITY / 4.0;
    let mut plant = Plant::new(params);
    let state = State {
        p: Vec3::new(0.0, 0.0, 2.0),
        v: Vec3::zeros(),
        q: Quat::identity(),
        w: Vec3::zeros(),
        rotor_thrust: [hover; 4],
    };
    plant.reset(state, 0.0, cmd, 3);
    plant
}

/// Full, idle and hover commands under errors of both signs: each rotor gives
/// (1 + e) times what the mixer asks for, limited to [f_min, f_max]: at full command a +5 %
/// error gives f_max, not 1.05 f_max, and at idle a -5 % error gives f_min; within the limits
/// the error still scales the thrust (hover: (1 + e) times the hover thrust).
///
/// Catches: the thrust error applied after the rotors' limits (a rotor above its maximum).
#[test]
fn no_rotor_exceeds_its_limits_under_the_thrust_error() {
    let v = PlantParams::realistic().vehicle;
    let (f_min, f_max) = (v.rotor_thrust_min, v.rotor_thrust_max());
    let full = RateCommand { c_cmd: 2.0 * v.collective_max(), w_des: Vec3::zeros(), w_dot_des: Vec3::zeros() };
    let idle = RateCommand { c_cmd: 0.0, ..full };
    let hover = RateCommand { c_cmd: GRAVITY, ..full };
    for e in [0.05, -0.05, 0.3] {
        for (cmd, asked) in [(full, f_max), (idle, f_min), (hover, v.mass * GRAVITY / 4.0)] {
            let mut p = plant(e, cmd);
            p.advance(0.01);
            let want = ((1.0 + e) * asked).clamp(f_min, f_max);
            for &f in &p.state().rotor_thrust {
                let what = format!("e {e}, c_cmd {}: rotor thrust {f} N", cmd.c_cmd);
                assert!((f_min..=f_max).contains(&f), "{what} outside [{f_min}, {f_max}]");
                assert!((f - want).abs() < 1e-9 * f_max, "{what}, want {want} N");
            }
        }
    }
}

/// A whole flight that pushes the rotors to their maximum: the paper lemniscate with a +20 %
/// thrust error on a vehicle of thrust-to-weight 1.3, whose rotors then saturate in the turns. They
/// reach f_max and never pass it.
///
/// Catches: the thrust error applied after the rotors' limits.
#[test]
fn a_flight_at_the_rotor_limit_never_passes_it() {
    let base = common::load("paper_lemniscate");
    let mut file = base.file().clone();
    file.plant.thrust_error = Some(0.2);
    file.vehicle.thrust_to_weight = 1.3;
    let mut s =
        quadzen_sim::scenario::Scenario::from_file(file, "lemniscate at the limit").unwrap_or_else(|e| panic!("{e}"));
    s.set_controller(ControllerVariant::DragAware, Some(DragCoefficients::CIRCLE_ID));
    let f_max = s.plant().vehicle.rotor_thrust_max();
    let mut top: f64 = 0.0;
    let r = quadzen_sim::fly(&s, |rec, _| top = rec.rotor_thrust.iter().fold(top, |m, &f| m.max(f)));
    assert_eq!(r.crash, None);
    assert!(top <= f_max, "a rotor gave {top} N, above its maximum {f_max} N");
    assert!(top > (1.0 - 1e-6) * f_max, "the flight should reach the rotors' maximum {f_max} N: {top} N");
    eprintln!("highest rotor thrust {top:.4} N of f_max {f_max:.4} N");
}

/// Two plants stepped in lanes (`Plant::advance_pair`) at full command under thrust errors of
/// both signs end bit for bit where each ends alone, within the rotors' limits.
///
/// Catches: the limits left out of the paired chain only.
#[test]
fn paired_plants_keep_the_limits_bit_for_bit() {
    let v = PlantParams::realistic().vehicle;
    let full =
        RateCommand { c_cmd: 2.0 * v.collective_max(), w_des: Vec3::new(3.0, -2.0, 1.0), w_dot_des: Vec3::zeros() };
    let (mut a, mut b) = (plant(0.05, full), plant(-0.05, full));
    let (mut lone_a, mut lone_b) = (a.clone(), b.clone());
    for _ in 0..5 {
        Plant::advance_pair(&mut a, &mut b, 0.01);
        lone_a.advance(0.01);
        lone_b.advance(0.01);
    }
    assert_eq!(a.state(), lone_a.state());
    assert_eq!(b.state(), lone_b.state());
    let f_max = v.rotor_thrust_max();
    assert!(a.state().rotor_thrust.iter().all(|&f| f <= f_max), "{:?}", a.state().rotor_thrust);
    assert!(a.state().rotor_thrust.contains(&f_max), "a rotor at its limit: {:?}", a.state().rotor_thrust);
}
