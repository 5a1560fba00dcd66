//! Viewing a handle's envs in rerun from the server: the client asks at `make`, the server logs.

use std::sync::Arc;

use anyhow::{Result, anyhow};
use quadzen_sim::env::{BatchOutput, TrackEnvBatch};
use quadzen_sim::scenario::Scenario;

use super::viewer_slots::ViewerSlot;
use crate::viz::{self, FlightLogger, LinkState, Sink};

/// The logger of one viewed env.
struct EnvViewer {
    env: usize,
    logger: FlightLogger,
}

/// A handle's viewer: the loggers of its viewed envs, the health of a `connect=` link, and the
/// slot of the server's viewer cap a `save=` stream holds (a link holds its own slot until its
/// thread ends). Empty when not viewing.
#[derive(Default)]
pub struct Viewers {
    // Dropped in this order: the loggers send what they buffered, then the slot goes.
    envs: Vec<EnvViewer>,
    link: Option<Arc<LinkState>>,
    _slot: Option<ViewerSlot>,
}

impl Viewers {
    /// Whether no env is viewed.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Stops viewing. Never waits on a viewer: a `connect=` link finishes on its own thread.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Why the link dropped the viewer, if it did.
    fn failure(&self) -> Result<()> {
        match self.link.as_ref().and_then(|l| l.failure()) {
            Some(why) => Err(anyhow!("{why}")),
            None => Ok(()),
        }
    }
}

/// Longest `view_run`, in characters.
const MAX_VIEW_RUN: usize = 64;
/// Longest `recording_id`, in bytes.
const MAX_RECORDING_ID: usize = 256;

/// What a `make` request asks to view, its sink already allowed by the server's policy.
pub struct ViewRequest<'a> {
    /// Where the recording goes.
    pub sink: &'a Sink,
    /// The sink as the request spelled it, for messages.
    pub spec: &'a str,
    /// The envs to view (env 0 when empty).
    pub envs: &'a [u32],
    /// The `<run>` name; empty for `env<i>`.
    pub run: &'a str,
    /// The rerun recording id; empty for a fresh one.
    pub recording_id: &'a str,
}

/// Checks `view_run` and `recording_id` of a `make` request; the message names the field.
pub fn check_names(view_run: &str, recording_id: &str) -> Result<(), String> {
    // Only ASCII passes, so bytes are characters. These characters need no escaping in a
    // rerun entity path.
    if !view_run.is_empty()
        && (view_run.len() > MAX_VIEW_RUN || !view_run.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c)))
    {
        return Err(format!(
            "view_run {:?}: expected 1 to {MAX_VIEW_RUN} characters of A-Z, a-z, 0-9, `_`, `.`, `-` (or empty for env<i>)",
            view_run.chars().take(MAX_VIEW_RUN + 1).collect::<String>()
        ));
    }
    // `world/<scene>/reference` holds the reference path; a run of that name would mix into it.
    if view_run == "reference" {
        return Err("view_run \"reference\": reserved for the reference path; choose another name".into());
    }
    if recording_id.len() > MAX_RECORDING_ID {
        return Err(format!(
            "recording_id: expected at most {MAX_RECORDING_ID} bytes without control characters (or empty for a fresh id), got {} bytes",
            recording_id.len()
        ));
    }
    if let Some((i, what)) = quadzen_sim::scenario::first_unprintable(recording_id) {
        return Err(format!(
            "recording_id: character {i} is {what}; expected no control or bidirectional characters (or empty for a fresh id)"
        ));
    }
    Ok(())
}

/// The `<run>` name of viewed env `env` when `count` envs are viewed: `env<i>` unnamed, the
/// name itself for one env, `<name>-env<i>` for several.
fn run_name(view_run: &str, env: usize, count: usize) -> String {
    match (view_run.is_empty(), count) {
        (true, _) => format!("env{env}"),
        (false, 1) => view_run.to_string(),
        (false, _) => format!("{view_run}-env{env}"),
    }
}

/// The palette slot of the `k`-th viewed env: named runs start at a slot of their name, so
/// handles that each view one env under different names differ in colour.
fn color_slot(view_run: &str, k: usize) -> usize {
    if view_run.is_empty() { k } else { viz::name_slot(view_run) + k }
}

/// Opens the viewer `req.sink` for envs `req.envs` (env 0 when empty), with names already
/// passed by [`check_names`], holding `slot` of the server's viewer cap. A `connect=` viewer
/// gets a guarded link (`viz::open_guarded`) on the current Tokio runtime. `Ok((empty,
/// message))` when no viewer could be reached: the envs run without viewing and the client is
/// told why.
pub fn open(
    req: &ViewRequest<'_>,
    scenario: &Scenario,
    num_envs: usize,
    slot: ViewerSlot,
) -> Result<(Viewers, String)> {
    let spec = req.spec;
    let indices: Vec<usize> =
        if req.envs.is_empty() { vec![0] } else { req.envs.iter().map(|&i| i as usize).collect() };
    if let Some(bad) = indices.iter().find(|&&i| i >= num_envs) {
        anyhow::bail!("view_envs: env {bad} does not exist in a handle of {num_envs} envs");
    }
    let recording_id = (!req.recording_id.is_empty()).then_some(req.recording_id);
    let opened = match req.sink {
        Sink::Connect(url) => {
            let runtime = tokio::runtime::Handle::try_current()
                .map_err(|e| anyhow!("viewer `{spec}`: no async runtime for its link: {e}"))?;
            viz::open_guarded(url, viz::SERVE_APPLICATION, recording_id, &runtime, Box::new(slot))?
                .map(|(rec, link)| (rec, Some(link), None))
        }
        sink => viz::open(sink, viz::SERVE_APPLICATION, recording_id)?.map(|rec| (rec, None, Some(slot))),
    };
    let Some((rec, link, slot)) = opened else {
        return Ok((
            Viewers::default(),
            format!("no rerun viewer reachable for `{spec}`; the envs run without viewing"),
        ));
    };
    let scene = scenario.name().to_string();
    viz::log_scene(&rec, &scene, scenario.reference(), scenario.warmup() + scenario.duration())?;
    viz::send_blueprint(&rec, std::slice::from_ref(&scene))?;
    let envs = indices
        .iter()
        .enumerate()
        .map(|(k, &env)| {
            let run = run_name(req.run, env, indices.len());
            let color = viz::color_for(&run, color_slot(req.run, k));
            FlightLogger::new(&rec, &scene, &run, color, &scenario.plant().vehicle, k == 0)
                .map(|logger| EnvViewer { env, logger })
        })
        .collect::<Result<Vec<_>>>()?;
    let viewers = Viewers { envs, link, _slot: slot };
    // A viewer dropped while the scene went out is reported now, at `make`.
    match viewers.failure() {
        Ok(()) => Ok((viewers, String::new())),
        Err(e) => Ok((Viewers::default(), format!("rerun viewer `{spec}` dropped: {e}; the envs run without viewing"))),
    }
}

/// Logs what the last step or reset did to the viewed envs; an error once the link has dropped
/// the viewer.
pub fn after_step(viewers: &mut Viewers, batch: &TrackEnvBatch, out: &BatchOutput) -> Result<()> {
    viewers.failure()?;
    for v in &mut viewers.envs {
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
pub fn after_reset(viewers: &mut Viewers, out: &BatchOutput) -> Result<()> {
    viewers.failure()?;
    for v in &mut viewers.envs {
        if out.reset_mask.get(v.env).copied() == Some(1) {
            v.logger.new_episode()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_are_env_i_unless_named_then_the_name_or_name_env_i() {
        assert_eq!(run_name("", 3, 1), "env3");
        assert_eq!(run_name("", 0, 2), "env0");
        assert_eq!(run_name("alpha", 3, 1), "alpha");
        assert_eq!(run_name("alpha", 0, 2), "alpha-env0");
        assert_eq!(run_name("alpha", 1, 2), "alpha-env1");
    }

    #[test]
    fn view_run_is_empty_or_1_to_64_safe_characters() {
        for ok in ["", "a", "alpha", "ppo_seed-3.v2", &"x".repeat(64)] {
            assert_eq!(check_names(ok, ""), Ok(()), "{ok}");
        }
        for bad in ["a/b", "a b", "é", "a\\b", "reference", &"x".repeat(65)] {
            let err = check_names(bad, "").expect_err(bad);
            assert!(err.starts_with("view_run"), "{err}");
        }
    }

    #[test]
    fn recording_id_is_short_and_printable() {
        assert_eq!(check_names("", "0f8e2c1a-7d44-4c8e-9b0b-3b1d2c4e5f60"), Ok(()));
        for bad in ["a\nb".to_string(), "x".repeat(257), "ab\u{202e}c".to_string()] {
            let err = check_names("", &bad).expect_err("refused");
            assert!(err.starts_with("recording_id"), "{err}");
        }
    }

    #[test]
    fn fixed_colours_stay_and_named_runs_spread_over_the_palette() {
        assert_eq!(viz::color_for("no-drag", color_slot("no-drag", 0)), [31, 119, 180]);
        assert_eq!(viz::color_for("drag-aware", color_slot("drag-aware", 0)), [214, 39, 40]);
        assert_eq!(viz::color_for("circle-id", 5), [214, 39, 40]);
        // Unnamed envs of one handle take the palette in turn.
        assert_ne!(viz::color_for("env0", color_slot("", 0)), viz::color_for("env1", color_slot("", 1)));
        // Named runs, one env each, do not all take the first slot.
        let names = ["alpha", "beta", "gamma", "delta", "ppo", "sac", "td3", "residual"];
        let colours: std::collections::HashSet<[u8; 3]> =
            names.iter().map(|n| viz::color_for(n, color_slot(n, 0))).collect();
        assert!(colours.len() > 2, "{colours:?}");
        // A handle viewing several envs of one name gives each its own colour.
        assert_ne!(
            viz::color_for("alpha-env0", color_slot("alpha", 0)),
            viz::color_for("alpha-env1", color_slot("alpha", 1))
        );
    }
}
