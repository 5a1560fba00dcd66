//! A fixed workload for instruction counting (`valgrind --tool=callgrind`, repeatable on a
//! shared machine): the bare control step (`Flight::step`, the baseline controller and the
//! plant) and the env batch step (`TrackEnvBatch::step`: the same step plus action mapping,
//! reward, observation, info and autoreset) of one scenario, each behind a function of its own
//! so that callgrind's inclusive cost of that function is the cost of exactly those calls.
//! `server/sim/step_cost.py` runs it and divides; docs/benchmarks.md has the figures.
//!
//! `step_cost SCENARIO.toml [STEPS] [N,N,...]`: STEPS bare steps, then STEPS batch steps for
//! each N (default 1,16; below 32 envs a batch steps on the calling thread, so callgrind sees
//! all of its work). The bare flight is reset whenever the scenario's episode is over, outside
//! the measured function, as an env would be; the batch autoresets by itself (next step), zero
//! actions, so that it flies what the bare flight flies.

use std::hint::black_box;
use std::sync::Arc;

use quadzen_sim::env::{AutoresetMode, BatchOutput, EnvError, TrackEnvBatch};
use quadzen_sim::scenario::Scenario;
use quadzen_sim::{Flight, StepRecord};

#[inline(never)]
fn bare_step(flight: &mut Flight) -> StepRecord {
    flight.step()
}

#[inline(never)]
fn batch_step(batch: &mut TrackEnvBatch, actions: &[f32], out: &mut BatchOutput) -> Result<(), EnvError> {
    batch.step(actions, out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: step_cost SCENARIO.toml [STEPS] [N,N,...]")?;
    let steps: usize = args.next().map_or(Ok(2000), |s| s.parse())?;
    let ns: Vec<usize> =
        args.next().unwrap_or_else(|| "1,16".into()).split(',').map(str::parse).collect::<Result<_, _>>()?;
    let text = std::fs::read_to_string(&path)?;
    let scenario = Arc::new(Scenario::from_toml(&text, &path)?);

    let mut flight = scenario.flight();
    let episode = scenario.total_steps();
    let mut e = 0.0;
    for k in 0..steps {
        if k > 0 && k % episode == 0 {
            flight.reset(scenario.seed().wrapping_add(k as u64));
        }
        e += black_box(bare_step(&mut flight)).e_p;
    }
    println!("bare: {steps} steps, mean |E_p| {:.6} m", e / steps as f64);

    for n in ns {
        let mut batch = TrackEnvBatch::new(scenario.clone(), n, 0, AutoresetMode::NextStep);
        let mut out = BatchOutput::default();
        batch.reset(None, None, &mut out)?;
        let actions = vec![0.0_f32; 4 * n];
        let mut e = 0.0;
        for _ in 0..steps {
            batch_step(&mut batch, black_box(&actions), &mut out)?;
            e += out.e_p.iter().map(|x| f64::from(*x)).sum::<f64>();
        }
        println!("batch n={n}: {steps} steps, mean |E_p| {:.6} m", e / (steps * n) as f64);
    }
    Ok(())
}
