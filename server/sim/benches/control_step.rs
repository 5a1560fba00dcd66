//! One control step at 55 Hz with the 1 kHz rate loop on the realistic plant (issue: simulation
//! core §8), beside its parts so the figure can be read as ratios within one run.
//!
//! `cargo bench -p quadzen-sim --bench control_step`

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use quadzen_sim::env::TrackEnv;
use quadzen_sim::scenario::Scenario;

const CIRCLE: &str = include_str!("../../../scenarios/circle.toml");

fn scenario(edit: impl FnOnce(&str) -> String) -> Scenario {
    Scenario::from_toml(&edit(CIRCLE), "circle.toml").expect("circle.toml parses")
}

fn bench(c: &mut Criterion) {
    let realistic = scenario(|s| s.to_string());
    let ideal = scenario(|s| {
        s.replace("preset = \"realistic\"", "preset = \"ideal\"")
            .replace("actuation = \"rotors\"", "actuation = \"ideal\"")
            .replace("motor_lag = true", "motor_lag = false")
            .replace("gyroscopic = true", "gyroscopic = false")
    });
    let mut g = c.benchmark_group("control_step");

    // Re-start the flight every loop so it never leaves the circle.
    let loop_steps = (realistic.reference().period().unwrap_or(1.0) * realistic.control_hz()) as usize;
    for (name, s) in [("realistic_55hz_1khz", &realistic), ("ideal_55hz_1khz", &ideal)] {
        let mut flight = s.flight();
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                if k % loop_steps == 0 {
                    flight.reset(0);
                }
                black_box(flight.step())
            })
        });
    }

    let mut flight = realistic.flight();
    g.bench_function("controller_only", |b| b.iter(|| black_box(flight.nominal())));
    g.finish();

    // One env step: the flight's step plus the action mapping, reward, info and observation.
    // The second env runs one physics step per control step and the most horizons allowed,
    // so that the observation's share of the step is as large as a scenario can make it.
    let obs_heavy = scenario(|s| {
        s.replace("rate_hz = 1000.0", "rate_hz = 55.0")
            + "[env]\nhorizons = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2]\n"
    });
    let mut g = c.benchmark_group("env_step");
    for (name, s) in [("residual_circle", realistic), ("residual_circle_1_physics_step_16_horizons", obs_heavy)] {
        let mut env = TrackEnv::new(Arc::new(s), 0);
        let mut obs = vec![0.0; env.observation_len()];
        env.reset(Some(0), &mut obs);
        let mut k = 0usize;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                if env.done() {
                    env.reset(None, &mut obs);
                }
                let a = [0.1 * (k as f32 * 0.01).sin(), 0.05, -0.05, 0.0];
                black_box(env.step(&a, &mut obs))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
