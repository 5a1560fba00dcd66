//! Flies N control steps of a scenario file: a fixed workload for instruction counting
//! (`valgrind --tool=callgrind`), which is repeatable on a shared, noisy machine.
//!
//! `cargo run --release -p quadzen-sim --example fly_steps -- scenarios/circle.toml 5000`

use std::hint::black_box;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: fly_steps SCENARIO.toml [STEPS]")?;
    let steps: usize = args.next().map_or(Ok(5000), |s| s.parse())?;
    let text = std::fs::read_to_string(&path)?;
    let scenario = quadzen_sim::scenario::Scenario::from_toml(&text, &path)?;
    let mut flight = scenario.flight();
    let mut e = 0.0;
    for _ in 0..steps {
        e += black_box(flight.step()).e_p;
    }
    println!("{steps} steps, mean |E_p| {:.4} m", e / steps as f64);
    Ok(())
}
