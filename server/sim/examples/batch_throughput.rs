//! In-process throughput of `TrackEnvBatch` (no network): env-steps per second for each N.
//! The reference (d) of the Python benchmark `client_py/benchmarks/throughput.py`.
//!
//! `cargo run --release -p quadzen-sim --example batch_throughput -- scenarios/train_random.toml 1,16,256,1024 2.0`
//!
//! Arguments: scenario file, comma-separated N list, seconds per N (default 2), most steps per
//! N (default 100000). Prints one JSON line per N:
//! `{"n":N,"steps":S,"seconds":T,"steps_per_s":X,"us_per_batch_step":Y}` where `steps_per_s`
//! counts env-steps (batch steps x N).

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use quadzen_sim::env::{AutoresetMode, BatchOutput, TrackEnvBatch};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: batch_throughput SCENARIO.toml [N,N,...] [SECONDS] [MAX_STEPS]";
    let path = args.next().ok_or(usage)?;
    let ns: Vec<usize> =
        args.next().unwrap_or_else(|| "1,16,256,1024".into()).split(',').map(str::parse).collect::<Result<_, _>>()?;
    let seconds: f64 = args.next().map_or(Ok(2.0), |s| s.parse())?;
    let max_steps: u64 = args.next().map_or(Ok(100_000), |s| s.parse())?;
    let text = std::fs::read_to_string(&path)?;
    let scenario = Arc::new(quadzen_sim::scenario::Scenario::from_toml(&text, &path)?);
    let budget = Duration::from_secs_f64(seconds);
    for n in ns {
        let mut batch = TrackEnvBatch::new(scenario.clone(), n, 0, AutoresetMode::NextStep);
        let mut out = BatchOutput::default();
        batch.reset(None, None, &mut out)?;
        let actions = vec![0.0_f32; 4 * n];
        // Warm-up: a tenth of the budget, at most 1000 steps (thread pool, caches).
        let warm = Instant::now();
        for _ in 0..1000 {
            batch.step(&actions, &mut out)?;
            if warm.elapsed() > budget / 10 {
                break;
            }
        }
        let start = Instant::now();
        let mut steps = 0_u64;
        while steps < max_steps && start.elapsed() < budget {
            batch.step(black_box(&actions), &mut out)?;
            black_box(&out);
            steps += 1;
        }
        let t = start.elapsed().as_secs_f64();
        let env_steps = steps as f64 * n as f64;
        println!(
            "{{\"n\":{n},\"steps\":{steps},\"seconds\":{t:.6},\"steps_per_s\":{:.1},\"us_per_batch_step\":{:.3}}}",
            env_steps / t,
            t / steps as f64 * 1e6
        );
    }
    Ok(())
}
