//! Flies scenario files end to end (as `quadzen eval` does) and prints every control step's
//! true position at full precision, then each flight's E_a: two builds' outputs compared line
//! by line show how far a change to the plant's numerics moves the results
//! (docs/benchmarks.md, "Issue 15: a leaner core").
//!
//! `flight_trace SCENARIO.toml...` prints `step <name> <k> <x> <y> <z>` per control step and
//! `flight <name> <steps> <E_a or crash>` per flight; floats in Rust's shortest round-trip form.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        return Err("usage: flight_trace SCENARIO.toml...".into());
    }
    for path in paths {
        let text = std::fs::read_to_string(&path)?;
        let scenario = quadzen_sim::scenario::Scenario::from_toml(&text, &path)?;
        let name = scenario.name().to_string();
        let mut k = 0;
        let report = quadzen_sim::fly(&scenario, |rec, _| {
            println!("step {name} {k} {:?} {:?} {:?}", rec.p.x, rec.p.y, rec.p.z);
            k += 1;
        });
        match report.e_a() {
            Some(e_a) => println!("flight {name} {} {e_a:?}", report.steps),
            None => println!("flight {name} {} crash {:?}", report.steps, report.crash),
        }
    }
    Ok(())
}
