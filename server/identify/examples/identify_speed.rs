//! Wall time of a 70-iteration identification of (d_x, d_y) at two loops per flight (issue 5
//! §4), against the time of one flight of the same length measured in the same run.
//!
//! `cargo run --release -p quadzen-identify --example identify_speed [SCENARIO.toml]`

use std::time::{Duration, Instant};

use quadzen_identify::{IdentifyConfig, IdentifyError, evaluate, identify};
use quadzen_sim::{control::DragCoefficients, scenario::Scenario};

const REPEATS: usize = 7;

/// Best of several timings: on a shared machine, interference only ever adds time.
fn best(v: Vec<Duration>) -> Duration {
    v.into_iter().min().unwrap_or_default()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // CARGO_MANIFEST_DIR at run time: a binary built from another checkout sharing the
    // target dir would otherwise read that checkout's files.
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    let default = format!("{dir}/../../scenarios/circle.toml");
    let path = std::env::args().nth(1).unwrap_or(default);
    let scenario = Scenario::from_toml(&std::fs::read_to_string(&path)?, &path)?;
    let mut config = IdentifyConfig::new(scenario);
    config.tol = 0.0; // exactly max_iter iterations
    config.max_iter = 70;

    // Baseline: one flight of the identification's length (1 warm-up + 2 measured loops), the
    // mean of a batch of 41 flown back to back, best of 3 batches.
    let flight = best(
        (0..3)
            .map(|_| {
                let t = Instant::now();
                for i in 0..41 {
                    let d = DragCoefficients { dx: 0.3 + 0.01 * i as f64, dy: 0.3, dz: 0.0, kh: 0.0 };
                    std::hint::black_box(evaluate(&config, d)?);
                }
                Ok(t.elapsed() / 41)
            })
            .collect::<Result<Vec<_>, IdentifyError>>()?,
    );
    println!(
        "one flight of {} loops: {:.2} ms (batch mean, best of 3)",
        config.loops + config.warmup_loops,
        ms(flight)
    );

    let checkpoint = std::env::temp_dir().join(format!("identify_speed-{}.json", std::process::id()));
    for (jobs, with_checkpoint) in [(1, false), (0, false), (1, true)] {
        config.parallelism = jobs;
        config.checkpoint = with_checkpoint.then(|| checkpoint.clone());
        let mut walls = Vec::new();
        let mut last = None;
        for _ in 0..REPEATS {
            let _ = std::fs::remove_file(&checkpoint);
            let t = Instant::now();
            last = Some(identify(&config, |_| {})?);
            walls.push(t.elapsed());
        }
        let (o, wall) = (last.ok_or("no run")?, best(walls));
        let mut jobs =
            if jobs == 0 { format!("{} (all cores)", rayon::current_num_threads()) } else { jobs.to_string() };
        if with_checkpoint {
            jobs.push_str(", --checkpoint");
        }
        println!(
            "{} iterations, jobs {jobs}: best {:.0} ms wall of {REPEATS} runs = {:.0} single flights' worth; \
             {} flights flown (dx {:.4}, dy {:.4}, E_a {:.3} cm)",
            o.iterations,
            ms(wall),
            wall.as_secs_f64() / flight.as_secs_f64(),
            o.flights,
            o.coefficients.dx,
            o.coefficients.dy,
            100.0 * o.cost
        );
    }
    let _ = std::fs::remove_file(&checkpoint);
    Ok(())
}

fn ms(d: Duration) -> f64 {
    1e3 * d.as_secs_f64()
}
