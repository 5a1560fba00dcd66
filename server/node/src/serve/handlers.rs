//! One function per operation: request bytes in, reply bytes or an `ErrorReply` out. No zenoh
//! here, so every case is testable directly.

use std::sync::Arc;
use std::time::Instant;

use quadzen_protocol::{
    BatchReplyRef, CloseReply, CloseRequest, DecodeError, ErrorCode, ErrorReply, Hello, HelloReply, MakeReply,
    MakeRequest, Operation, PROTOCOL_VERSION, ResetRequest, SpaceSpec, StepRequest, decode_request, encode,
};
use quadzen_sim::Scenario;
use quadzen_sim::env::{
    ActionMode, AutoresetMode, BatchOutput, BoxSpace, EnvError, PRIVILEGED_NAMES, TrackEnvBatch, action_space,
    observation_space,
};

use super::overrides;
use super::registry::{Handle, Registry, lock};
use super::view;
use crate::scenarios::BUILTIN;

/// Limits that keep one client from taking the server down.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Envs in one handle.
    pub max_envs_per_handle: usize,
    /// Envs over all handles.
    pub max_envs_total: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_envs_per_handle: 4096, max_envs_total: 16384 }
    }
}

/// The server's state: handles and limits.
pub struct Server {
    /// Live handles.
    pub registry: Registry,
    /// Limits.
    pub limits: Limits,
}

type Reply = Result<Vec<u8>, ErrorReply>;

fn decode_err(e: DecodeError) -> ErrorReply {
    let code = match e {
        DecodeError::Version { .. } => ErrorCode::VersionMismatch,
        DecodeError::TooLarge(_) | DecodeError::DeclaredTooLarge => ErrorCode::TooLarge,
        _ => ErrorCode::Malformed,
    };
    ErrorReply::new(code, e.to_string())
}

fn env_err(e: EnvError) -> ErrorReply {
    let code = match e {
        EnvError::ActionShape { .. } | EnvError::NonFinite { .. } => ErrorCode::BadAction,
        EnvError::NeedsReset { .. } => ErrorCode::NeedsReset,
        EnvError::SeedCount { .. } | EnvError::MaskLength { .. } => ErrorCode::BadReset,
    };
    ErrorReply::new(code, e.to_string())
}

/// The step has happened; a failing viewer must not cost the client its result.
fn stop_viewing(viewers: &mut Vec<view::EnvViewer>, e: anyhow::Error) {
    tracing::warn!("viewer failed, viewing stopped for this handle: {e:#}");
    viewers.clear();
}

fn space(b: BoxSpace) -> SpaceSpec {
    SpaceSpec { shape: vec![b.len() as u32], dtype: "float32".into(), low: b.low, high: b.high, names: b.names }
}

impl Server {
    /// A server with no handles.
    pub fn new(limits: Limits) -> Self {
        Self { registry: Registry::default(), limits }
    }

    /// Handles one request of operation `op`.
    pub fn handle(&self, op: Operation, payload: &[u8]) -> Reply {
        match op {
            Operation::Hello => self.hello(payload),
            Operation::Make => self.make(payload),
            Operation::Reset => self.reset(payload),
            Operation::Step => self.step(payload),
            Operation::Close => self.close(payload),
        }
    }

    fn hello(&self, payload: &[u8]) -> Reply {
        let _: Hello = decode_request(payload).map_err(decode_err)?;
        Ok(encode(&HelloReply {
            protocol_version: PROTOCOL_VERSION,
            server_version: env!("CARGO_PKG_VERSION").into(),
            capabilities: ["autoreset:next_step", "autoreset:same_step", "autoreset:disabled", "inline_scenarios"]
                .map(String::from)
                .into(),
            scenarios: BUILTIN.iter().map(|(n, _)| n.to_string()).collect(),
            live_handles: self.registry.len() as u64,
            live_envs: self.registry.total_envs() as u64,
        }))
    }

    fn make(&self, payload: &[u8]) -> Reply {
        let req: MakeRequest = decode_request(payload).map_err(decode_err)?;
        let n = req.num_envs as usize;
        if n == 0 || n > self.limits.max_envs_per_handle {
            return Err(ErrorReply::new(
                ErrorCode::Limit,
                format!("num_envs = {n}: must be between 1 and {}", self.limits.max_envs_per_handle),
            ));
        }
        if self.registry.total_envs() + n > self.limits.max_envs_total {
            return Err(ErrorReply::new(
                ErrorCode::Limit,
                format!(
                    "the server already runs {} envs; {n} more exceed its limit of {}",
                    self.registry.total_envs(),
                    self.limits.max_envs_total
                ),
            ));
        }
        let autoreset = match req.autoreset {
            0 => AutoresetMode::NextStep,
            1 => AutoresetMode::SameStep,
            2 => AutoresetMode::Disabled,
            x => {
                return Err(ErrorReply::new(
                    ErrorCode::Malformed,
                    format!("autoreset = {x}: allowed 0 (next-step), 1 (same-step), 2 (disabled)"),
                ));
            }
        };
        // Checked even without a viewer, so a name is refused the same way whether viewing is on.
        view::check_names(&req.view_run, &req.recording_id).map_err(|e| ErrorReply::new(ErrorCode::Malformed, e))?;
        let (text, source) = if req.inline == 1 {
            (req.scenario.clone(), "inline scenario".to_string())
        } else {
            match BUILTIN.iter().find(|(name, _)| *name == req.scenario) {
                Some((name, text)) => (text.to_string(), format!("built-in scenario `{name}`")),
                None => {
                    let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                    return Err(ErrorReply::new(
                        ErrorCode::BadScenario,
                        format!("unknown scenario `{}`; built-in: {}", req.scenario, names.join(", ")),
                    ));
                }
            }
        };
        let (text, source) = if req.overrides_json.trim().is_empty() {
            (text, source)
        } else {
            let merged = overrides::apply(&text, &req.overrides_json)
                .map_err(|e| ErrorReply::new(ErrorCode::BadScenario, format!("{source}: {e:#}")))?;
            (merged, format!("{source} with overrides {}", req.overrides_json))
        };
        let scenario =
            Scenario::from_toml(&text, &source).map_err(|e| ErrorReply::new(ErrorCode::BadScenario, e.to_string()))?;
        let scenario = Arc::new(scenario);
        let (viewers, viewer_status) = if req.viewer.is_empty() {
            (Vec::new(), String::new())
        } else {
            let view = view::ViewRequest {
                spec: &req.viewer,
                envs: &req.view_envs,
                run: &req.view_run,
                recording_id: &req.recording_id,
            };
            view::open(&view, &scenario, n).map_err(|e| ErrorReply::new(ErrorCode::Malformed, format!("{e:#}")))?
        };
        let batch = TrackEnvBatch::new(scenario.clone(), n, req.seed, autoreset);
        let reply_tail = MakeReply {
            handle: 0,
            num_envs: n as u32,
            observation: space(observation_space(&scenario.env)),
            action: space(action_space(scenario.env.action_mode)),
            privileged_names: PRIVILEGED_NAMES.map(String::from).into(),
            control_dt: 1.0 / scenario.control_hz,
            max_episode_steps: scenario.total_steps() as u64,
            scenario_name: scenario.name.clone(),
            action_mode: match scenario.env.action_mode {
                ActionMode::Residual => "residual",
                ActionMode::Ctbr => "ctbr",
                ActionMode::None => "none",
            }
            .into(),
            autoreset: req.autoreset,
            viewer_status,
        };
        let handle = self.registry.insert(Handle {
            owner: req.client_id,
            batch,
            out: BatchOutput::default(),
            last_used: Instant::now(),
            viewers,
        });
        Ok(encode(&MakeReply { handle, ..reply_tail }))
    }

    fn with_handle(&self, id: u64, f: impl FnOnce(&mut Handle) -> Reply) -> Reply {
        let h = self.registry.get(id).ok_or_else(|| {
            ErrorReply::new(
                ErrorCode::UnknownHandle,
                format!("no environment handle {id}: never made, closed, or freed"),
            )
        })?;
        let mut h = lock(&h);
        h.last_used = Instant::now();
        f(&mut h)
    }

    fn reset(&self, payload: &[u8]) -> Reply {
        let req: ResetRequest = decode_request(payload).map_err(decode_err)?;
        self.with_handle(req.handle, |h| {
            let seeds = (!req.seeds.is_empty()).then_some(req.seeds.as_slice());
            let mask: Option<Vec<bool>> = (!req.mask.is_empty()).then(|| req.mask.iter().map(|m| *m != 0).collect());
            let Handle { batch, out, viewers, .. } = h;
            batch.reset(seeds, mask.as_deref(), out).map_err(env_err)?;
            if !viewers.is_empty()
                && let Err(e) = view::after_reset(viewers, out)
            {
                stop_viewing(viewers, e);
            }
            Ok(batch_reply(batch, out))
        })
    }

    fn step(&self, payload: &[u8]) -> Reply {
        let req: StepRequest = decode_request(payload).map_err(decode_err)?;
        self.with_handle(req.handle, |h| {
            let Handle { batch, out, viewers, .. } = h;
            batch.step(&req.actions, out).map_err(env_err)?;
            if !viewers.is_empty()
                && let Err(e) = view::after_step(viewers, batch, out)
            {
                stop_viewing(viewers, e);
            }
            Ok(batch_reply(batch, out))
        })
    }

    fn close(&self, payload: &[u8]) -> Reply {
        let req: CloseRequest = decode_request(payload).map_err(decode_err)?;
        Ok(encode(&CloseReply { closed: u8::from(self.registry.remove(req.handle)) }))
    }
}

fn batch_reply(batch: &TrackEnvBatch, out: &BatchOutput) -> Vec<u8> {
    // Only same-step autoreset has final observations; elsewhere they would be all zeros and,
    // at 1024 envs, 40 % of the reply.
    let same_step = batch.autoreset() == AutoresetMode::SameStep;
    let (final_obs, final_mask): (&[f32], &[u8]) =
        if same_step { (&out.final_obs, &out.final_mask) } else { (&[], &[]) };
    encode(&BatchReplyRef {
        num_envs: batch.len() as u32,
        obs_len: batch.observation_len() as u32,
        obs: &out.obs,
        reward: &out.reward,
        terminated: &out.terminated,
        truncated: &out.truncated,
        t: &out.t,
        e_p: &out.e_p,
        crash: &out.crash,
        privileged: &out.privileged,
        command: &out.command,
        final_obs,
        final_mask,
        reset_mask: &out.reset_mask,
    })
}
