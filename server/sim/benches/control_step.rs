//! One control step at 55 Hz with the 1 kHz rate loop on the realistic plant (issue: simulation
//! core §8), beside its parts so the figure can be read as ratios within one run.
//!
//! `cargo bench -p quadzen-sim --bench control_step`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use quadzen_sim::Scenario;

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
