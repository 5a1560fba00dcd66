//! Viewing a handle's envs in rerun from the server: the client asks at `make`, the server logs.

use anyhow::Result;
use quadzen_sim::Scenario;
use quadzen_sim::env::{BatchOutput, TrackEnvBatch};

use crate::viz::{self, FlightLogger, Sink};

/// The logger of one viewed env.
pub struct EnvViewer {
    env: usize,
    logger: FlightLogger,
}

/// Opens the viewer `spec` for envs `envs` (env 0 when empty). `Ok((vec![], message))` when no
/// viewer could be reached: the envs run without viewing and the client is told why.
pub fn open(spec: &str, envs: &[u32], scenario: &Scenario, num_envs: usize) -> Result<(Vec<EnvViewer>, String)> {
    let sink: Sink = spec.parse().map_err(|e: String| anyhow::anyhow!("viewer {e}"))?;
    let indices: Vec<usize> = if envs.is_empty() { vec![0] } else { envs.iter().map(|&i| i as usize).collect() };
    if let Some(bad) = indices.iter().find(|&&i| i >= num_envs) {
        anyhow::bail!("view_envs: env {bad} does not exist in a handle of {num_envs} envs");
    }
    let Some(rec) = viz::open(&sink, "quadzen serve")? else {
        return Ok((Vec::new(), format!("no rerun viewer reachable for `{spec}`; the envs run without viewing")));
    };
    let scene = scenario.name.clone();
    viz::log_scene(&rec, &scene, &scenario.reference, scenario.warmup + scenario.duration)?;
    viz::send_blueprint(&rec, std::slice::from_ref(&scene))?;
    let viewers = indices
        .iter()
        .enumerate()
        .map(|(k, &env)| {
            let run = format!("env{env}");
            FlightLogger::new(&rec, &scene, &run, viz::color_for(&run, k), &scenario.plant.vehicle, k == 0)
                .map(|logger| EnvViewer { env, logger })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((viewers, String::new()))
}

/// Logs what the last step or reset did to the viewed envs.
pub fn after_step(viewers: &mut [EnvViewer], batch: &TrackEnvBatch, out: &BatchOutput) -> Result<()> {
    for v in viewers {
        let ended_now = out.final_mask.get(v.env).copied() == Some(1);
        let was_reset = out.reset_mask.get(v.env).copied() == Some(1);
        if (!was_reset || ended_now)
            && let Some((record, reward)) = batch.envs().get(v.env).and_then(|e| e.last_step())
        {
            v.logger.push(&record, reward)?;
        }
        if was_reset {
            v.logger.new_episode()?;
        }
    }
    Ok(())
}

/// Marks a new episode for the viewed envs that a reset request reset.
pub fn after_reset(viewers: &mut [EnvViewer], out: &BatchOutput) -> Result<()> {
    for v in viewers {
        if out.reset_mask.get(v.env).copied() == Some(1) {
            v.logger.new_episode()?;
        }
    }
    Ok(())
}
