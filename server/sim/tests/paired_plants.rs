//! Two plants stepped in lockstep (`Plant::advance_pair`: both rigid bodies, and both actuation
//! chains when they are of one kind, in one SIMD register) end bit for bit where each stepped
//! alone ends, whatever differs between them; plants that cannot share a kernel step one by one.

use quadzen_sim::control::RateCommand;
use quadzen_sim::frames::Vec3;
use quadzen_sim::plant::{DragModel, Plant, PlantParams, State};

const CONTROL_DT: f64 = 1.0 / 55.0;

fn plant(params: &PlantParams, k: u64) -> Plant {
    let mut p = Plant::new(params.clone());
    let hover = params.vehicle.mass * 9.81 / 4.0;
    let mut s = State::at_rest(Vec3::new(0.1 * k as f64, -0.2, 1.0), hover);
    s.v = Vec3::new(1.0 + k as f64, -0.5, 0.2);
    s.w = Vec3::new(0.3, -0.2 * k as f64, 0.1);
    p.reset(s, 0.0, RateCommand { c_cmd: 9.81, ..RateCommand::default() }, 11 + k);
    p
}

/// A command that keeps every part of the plant busy: thrust and rates changing each period,
/// now and then into the mixer's limits.
fn command(step: usize, k: usize) -> RateCommand {
    let t = step as f64 * 0.37 + k as f64;
    RateCommand {
        c_cmd: 9.81 + 6.0 * t.sin(),
        w_des: Vec3::new(2.0 * t.cos(), -1.5 * (1.3 * t).sin(), 0.8 * t.sin()),
        w_dot_des: Vec3::new(10.0 * t.sin(), 5.0 * t.cos(), -3.0 * t.sin()),
    }
}

/// Everything a plant reports after `steps` control periods, exactly (Debug prints every f64
/// so that it reads back to the same bits).
fn fly(a: &mut Plant, b: &mut Plant, paired: bool, steps: usize) -> [String; 2] {
    for step in 0..steps {
        a.send(command(step, 0));
        b.send(command(step, 1));
        if paired {
            Plant::advance_pair(a, b, CONTROL_DT);
        } else {
            a.advance(CONTROL_DT);
            b.advance(CONTROL_DT);
        }
    }
    [a, b].map(|p| {
        let est = p.estimate();
        format!("{:?} {:?} {:?} {:?} {:?}", p.state(), p.time(), p.rotor_commands(), p.wind_velocity(), est)
    })
}

fn assert_pair_is_alone(pa: &PlantParams, pb: &PlantParams) {
    let alone = fly(&mut plant(pa, 0), &mut plant(pb, 1), false, 110);
    let paired = fly(&mut plant(pa, 0), &mut plant(pb, 1), true, 110);
    assert_eq!(paired, alone);
}

/// The realistic plant with everything on that differs per env in a randomised batch: mass,
/// drag, latency, wind and gusts, noise, the A and B terms.
fn busy(k: f64) -> PlantParams {
    let mut p = PlantParams::realistic();
    p.scale_mass(1.0 + 0.15 * k);
    p.drag = p.drag.map(|d| d * (1.0 + 0.3 * k));
    p.latency = 0.01 + 0.01 * k;
    p.wind.mean = [1.0 + k, -0.5, 0.0];
    p.wind.gust_std = [0.5, 0.3 + 0.1 * k, 0.2];
    p.wind.gust_time_constant = 0.5;
    p.noise.position = 0.001;
    p.noise.rate = 0.01;
    p
}

#[test]
fn a_pair_of_different_realistic_plants_steps_as_each_alone() {
    assert_pair_is_alone(&PlantParams::realistic(), &busy(1.0));
    assert_pair_is_alone(&busy(0.0), &busy(1.0));
    // With the motion-capture samples (effect (g)), which read the state every physics step.
    assert_pair_is_alone(&PlantParams::paper(), &PlantParams::paper());
}

#[test]
fn the_a_and_b_torque_terms_pair_too() {
    let mut a = busy(0.0);
    a.torque_drag_a = [0.01, 0.02, 0.0];
    a.torque_drag_b = [0.001, 0.001, 0.002];
    let mut b = busy(1.0);
    b.torque_drag_a = [0.02, 0.01, 0.0];
    b.torque_drag_b = [0.002, 0.0, 0.001];
    assert_pair_is_alone(&a, &b);
    // One with them and one without cannot share a kernel: stepped one by one.
    assert_pair_is_alone(&a, &busy(1.0));
}

#[test]
fn plants_that_cannot_pair_step_one_by_one() {
    // The ideal plant's rate loop acts inside the stages; the paper preset's loop runs at
    // 4 kHz, so its physics steps are not the realistic plant's.
    assert_pair_is_alone(&PlantParams::ideal(), &PlantParams::realistic());
    assert_pair_is_alone(&PlantParams::ideal(), &PlantParams::ideal());
    assert_pair_is_alone(&PlantParams::paper(), &PlantParams::realistic());
}

/// Changes of kind to the realistic plant's actuation chain: motors without lag, no
/// gyroscopic torque, constant drag.
const KINDS: [fn(&mut PlantParams); 3] =
    [|p| p.motor_lag = false, |p| p.gyroscopic = false, |p| p.drag_model = DragModel::Constant];

#[test]
fn the_actuation_chains_pair_whatever_their_numbers() {
    // Thrust error (effect (h)), the on-board mass, the rate-loop gains, the rotor limits and
    // the motors' time constant differ per lane.
    let mut a = busy(0.0);
    a.thrust_error = 0.035;
    a.rate_loop.kp = [25.0, 35.0, 8.0];
    a.vehicle.motor_time_constant *= 1.5;
    let mut b = busy(1.0);
    b.thrust_error = -0.02;
    b.vehicle.thrust_to_weight *= 0.8;
    b.vehicle.rotor_thrust_min = 0.2;
    assert_pair_is_alone(&a, &b);
    let fly_with_model_mass = |paired: bool| {
        let (mut pa, mut pb) = (plant(&a, 0), plant(&b, 1));
        pb.set_model_mass(1.1 * b.vehicle.mass);
        fly(&mut pa, &mut pb, paired, 110)
    };
    assert_eq!(fly_with_model_mass(true), fly_with_model_mass(false));
    // Both without motor lag, or without the gyroscopic torque, or with constant drag.
    for change in KINDS {
        let (mut a, mut b) = (a.clone(), b.clone());
        change(&mut a);
        change(&mut b);
        assert_pair_is_alone(&a, &b);
    }
}

#[test]
fn actuation_chains_of_different_kinds_step_one_by_one_under_a_paired_body() {
    for change in KINDS {
        let mut b = busy(1.0);
        change(&mut b);
        assert_pair_is_alone(&busy(0.0), &b);
        assert_pair_is_alone(&b, &busy(0.0));
    }
}

/// One plant reset between two advances while the other flies on: its rate loop's first
/// tick takes w' from the command, so the chains join a step late, bit for bit as alone.
#[test]
fn a_plant_reset_out_of_phase_pairs_again() {
    let (pa, pb) = (busy(0.0), busy(1.0));
    let run = |paired: bool| {
        let (mut a, mut b) = (plant(&pa, 0), plant(&pb, 1));
        fly(&mut a, &mut b, paired, 30);
        let s = State::at_rest(Vec3::new(0.0, 0.5, 1.5), pb.vehicle.mass * 9.81 / 4.0);
        b.reset(s, b.time(), RateCommand { c_cmd: 9.81, ..RateCommand::default() }, 99);
        fly(&mut a, &mut b, paired, 30)
    };
    assert_eq!(run(true), run(false));
}

/// The top of a fast vertical loop (docs/plant.md#vertical-loops): a collective of a few
/// percent of the maximum with rate demands the rotors cannot give, then full thrust, so that
/// the mixer raises the collective for roll and pitch (airmode) and gives up yaw, in one lane
/// or in both. The pair still ends bit for bit where each plant alone ends, and both lanes
/// spend many physics steps at a rotor limit.
#[test]
fn saturated_mixers_pair_bit_for_bit() {
    let saturating = |step: usize, k: usize| {
        let t = step as f64 * 0.21 + 0.5 * k as f64;
        let phase = (step / 7 + k) % 3;
        RateCommand {
            c_cmd: [1.5 + t.sin().abs(), 9.81, 38.0][phase],
            w_des: Vec3::new(12.0 * t.cos(), -10.0 * (1.3 * t).sin(), 6.0 * t.sin()),
            w_dot_des: Vec3::new(60.0 * t.sin(), 40.0 * t.cos(), -30.0 * t.sin()),
        }
    };
    let (pa, pb) = (busy(0.0), busy(1.0));
    let run = |paired: bool| {
        let (mut a, mut b) = (plant(&pa, 0), plant(&pb, 1));
        let mut at_limit = [0usize; 2];
        let mut out = Vec::new();
        for step in 0..110 {
            a.send(saturating(step, 0));
            b.send(saturating(step, 1));
            if paired {
                Plant::advance_pair(&mut a, &mut b, CONTROL_DT);
            } else {
                a.advance(CONTROL_DT);
                b.advance(CONTROL_DT);
            }
            for (n, p) in at_limit.iter_mut().zip([&a, &b]) {
                let v = &p.params().vehicle;
                let limit = |f: f64| f <= v.rotor_thrust_min + 1e-9 || f >= v.rotor_thrust_max() - 1e-9;
                *n += usize::from(p.rotor_commands().iter().any(|&f| limit(f)));
            }
            out.push(format!("{:?} {:?} | {:?} {:?}", a.state(), a.rotor_commands(), b.state(), b.rotor_commands()));
        }
        (out, at_limit)
    };
    let (paired, at_limit) = run(true);
    let (alone, _) = run(false);
    assert!(at_limit.iter().all(|&n| n > 30), "control steps ending at a rotor limit: {at_limit:?}");
    for (k, (p, a)) in paired.iter().zip(&alone).enumerate() {
        assert_eq!(p, a, "control step {k}");
    }
}
