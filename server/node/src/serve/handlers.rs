//! One function per operation: request bytes in, reply bytes or an `ErrorReply` out. No zenoh
//! here, so every case is testable directly.

use std::borrow::Cow;
use std::sync::{Arc, TryLockError};

use quadzen_protocol::{
    Autoreset, BatchReply, CloseReply, CloseRequest, DecodeError, ErrorCode, ErrorReply, Hello, HelloReply, MakeReply,
    MakeRequest, Operation, PROTOCOL_VERSION, RenderReply, RenderRequest, ResetRequest, ServerInfo, SpaceSpec,
    StepRequest, decode_request, encode, truncate,
};
use quadzen_sim::env::{
    AutoresetMode, BatchOutput, BoxSpace, EnvError, PRIVILEGED_NAMES, TrackEnvBatch, action_space, observation_space,
};
use quadzen_sim::scenario::ActionMode;
use quadzen_sim::scenario::Scenario;

use super::overrides;
use super::registry::{Handle, HandleId, Registry, lock};
use super::render;
use super::view;
use super::viewer_policy::ViewerPolicy;
use super::viewer_slots::ViewerSlots;
use crate::scenarios::BUILTIN;

/// Limits that keep one client from taking the server down. `docs/security.md` lists them.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Envs in one handle.
    pub max_envs_per_handle: usize,
    /// Envs over all handles.
    pub max_envs_total: usize,
    /// Physics steps one `step` request may cost: envs x physics sub-steps per control step.
    pub max_step_cost: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_envs_per_handle: 4096, max_envs_total: 16384, max_step_cost: DEFAULT_MAX_STEP_COST }
    }
}

/// 4096 envs of the realistic plant cost about 4096 x 18 physics steps a step; the default
/// leaves room for finer plants at full size, and bounds one request to well under a second.
pub const DEFAULT_MAX_STEP_COST: u64 = 4096 * 64;
/// Most physics steps a step may cost to be answered where its query arrives, without a hop to
/// a blocking thread (about 20 µs of simulation here): a few envs of the realistic plant, so a
/// client's small steps hold the queryable no longer than Zenoh's own work on a query does.
pub const INLINE_MAX_STEP_COST: u64 = 64;
/// Largest request answered inline, bytes (a step of 64 envs; decoding it is the only work
/// before the handle's cost is known).
const INLINE_MAX_PAYLOAD: usize = 1 << 10;
/// Longest client id, bytes (the client sends 32 hex digits).
const MAX_CLIENT_ID_BYTES: usize = 128;
/// Longest scenario in a `make`: a built-in name or inline TOML, bytes.
const MAX_SCENARIO_BYTES: usize = 256 << 10;
/// Longest overrides JSON, bytes.
const MAX_OVERRIDES_BYTES: usize = 64 << 10;
/// Most memory one handle's envs may hold, bytes (4096 envs of `train_random` take a few MiB).
const MAX_HANDLE_BYTES: u64 = 256 << 20;
/// Most envs one handle may view (each viewed env logs every step).
const MAX_VIEW_ENVS: usize = 16;
/// How much of a client's input an error message quotes, bytes.
const QUOTE_BYTES: usize = 200;

/// The server's state: handles, limits and what viewers a request may ask for.
pub struct Server {
    /// Live handles.
    pub registry: Registry,
    /// Limits.
    pub limits: Limits,
    /// Where a request may send recordings.
    pub viewers: ViewerPolicy,
    /// Live viewer streams, against `viewers.max_viewers`.
    pub viewer_slots: ViewerSlots,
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
fn stop_viewing(viewers: &mut view::Viewers, e: anyhow::Error) {
    tracing::warn!("viewer failed, viewing stopped for this handle: {e:#}");
    viewers.clear();
}

fn space(b: BoxSpace) -> SpaceSpec {
    SpaceSpec { shape: vec![b.len() as u32], dtype: "float32".into(), low: b.low, high: b.high, names: b.names }
}

impl Server {
    /// A server with no handles.
    pub fn new(limits: Limits, viewers: ViewerPolicy) -> Self {
        Self { registry: Registry::default(), limits, viewers, viewer_slots: ViewerSlots::default() }
    }

    /// Handles one request of operation `op`.
    pub fn handle(&self, op: Operation, payload: &[u8]) -> Reply {
        match op {
            Operation::Hello => self.hello(payload),
            Operation::Make => self.make(payload),
            Operation::Reset => self.reset(payload),
            Operation::Step => self.step(payload),
            Operation::Close => self.close(payload),
            Operation::Render => self.render(payload),
        }
    }

    /// The answer to a discovery query, JSON (see `ServerInfo`).
    pub fn info(&self, id: &str, host: &str, threads: u32) -> Vec<u8> {
        let info = ServerInfo {
            id: id.into(),
            host: host.into(),
            threads,
            env_limit: self.limits.max_envs_total as u64,
            envs_in_use: self.registry.envs_in_use() as u64,
            handles: self.registry.len() as u64,
            protocol_version: PROTOCOL_VERSION,
            server_version: env!("CARGO_PKG_VERSION").into(),
            build_id: env!("QUADZEN_BUILD_ID").into(),
        };
        serde_json::to_vec(&info).unwrap_or_default()
    }

    fn hello(&self, payload: &[u8]) -> Reply {
        let _: Hello = decode_request(payload).map_err(decode_err)?;
        Ok(encode(&HelloReply {
            protocol_version: PROTOCOL_VERSION,
            server_version: env!("CARGO_PKG_VERSION").into(),
            build_id: env!("QUADZEN_BUILD_ID").into(),
            capabilities: ["autoreset:next_step", "autoreset:same_step", "autoreset:disabled", "inline_scenarios"]
                .map(String::from)
                .into(),
            scenarios: BUILTIN.iter().map(|(n, _)| n.to_string()).collect(),
            live_handles: self.registry.len() as u64,
            live_envs: self.registry.envs_in_use() as u64,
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
        for (field, len, max) in [
            ("client_id", req.client_id.len(), MAX_CLIENT_ID_BYTES),
            ("scenario", req.scenario.len(), MAX_SCENARIO_BYTES),
            ("overrides_json", req.overrides_json.len(), MAX_OVERRIDES_BYTES),
        ] {
            if len > max {
                return Err(ErrorReply::new(
                    ErrorCode::TooLarge,
                    format!("{field} of {len} bytes exceeds the limit of {max} bytes"),
                ));
            }
        }
        let autoreset = match Autoreset::from_code(req.autoreset) {
            Some(Autoreset::NextStep) => AutoresetMode::NextStep,
            Some(Autoreset::SameStep) => AutoresetMode::SameStep,
            Some(Autoreset::Disabled) => AutoresetMode::Disabled,
            None => {
                return Err(ErrorReply::new(
                    ErrorCode::Malformed,
                    format!("autoreset = {}: allowed {}", req.autoreset, Autoreset::allowed()),
                ));
            }
        };
        // Checked even without a viewer, so a name is refused the same way whether viewing is on.
        view::check_names(&req.view_run, &req.recording_id).map_err(|e| ErrorReply::new(ErrorCode::Malformed, e))?;
        if req.view_envs.len() > MAX_VIEW_ENVS {
            return Err(ErrorReply::new(
                ErrorCode::Malformed,
                format!("view_envs: {} envs asked for, at most {MAX_VIEW_ENVS} may be viewed", req.view_envs.len()),
            ));
        }
        // The viewer takes a slot of the cap, then is checked against the server's policy,
        // before anything is built (so a refused `save=` leaves no file).
        let sink = if req.viewer.is_empty() {
            None
        } else {
            let max = self.viewers.max_viewers;
            let slot = self.viewer_slots.take(max).map_err(|live| {
                ErrorReply::new(
                    ErrorCode::Limit,
                    format!(
                        "viewer `{}`: the server already streams {live} viewers, its limit (--max-viewers {max}); \
                         close a viewed handle or make this one without a viewer",
                        truncate(req.viewer.clone(), QUOTE_BYTES)
                    ),
                )
            })?;
            Some((self.viewers.sink(&req.viewer).map_err(|e| ErrorReply::new(e.code(), e.to_string()))?, slot))
        };
        // Taken before the scenario is built, in one atomic step: concurrent makes cannot
        // together exceed the limit, and a refused make gives the envs back on return.
        let capacity = self.registry.reserve(n, self.limits.max_envs_total).map_err(|in_use| {
            ErrorReply::new(
                ErrorCode::Limit,
                format!(
                    "the server already runs {in_use} envs; {n} more exceed its limit of {}",
                    self.limits.max_envs_total
                ),
            )
        })?;
        let (text, source) = if req.inline == 1 {
            (req.scenario.clone(), "inline scenario".to_string())
        } else {
            match BUILTIN.iter().find(|(name, _)| *name == req.scenario) {
                Some((name, text)) => (text.to_string(), format!("built-in scenario `{name}`")),
                None => {
                    let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                    let quoted = truncate(req.scenario.clone(), QUOTE_BYTES);
                    // Quoted escaped when it holds what would rewrite a log line or a terminal.
                    let message = match quadzen_sim::scenario::first_unprintable(&req.scenario) {
                        Some((i, what)) => format!(
                            "scenario name {quoted:?}: character {i} is {what}; names hold no control or \
                             bidirectional characters; built-in: {}",
                            names.join(", ")
                        ),
                        None => format!("unknown scenario `{quoted}`; built-in: {}", names.join(", ")),
                    };
                    return Err(ErrorReply::new(ErrorCode::BadScenario, message));
                }
            }
        };
        let (text, source) = if req.overrides_json.trim().is_empty() {
            (text, source)
        } else {
            let merged = overrides::apply(&text, &req.overrides_json)
                .map_err(|e| ErrorReply::new(ErrorCode::BadScenario, format!("{source}: {e:#}")))?;
            (merged, format!("{source} with overrides {}", truncate(req.overrides_json.clone(), QUOTE_BYTES)))
        };
        let scenario =
            Scenario::from_toml(&text, &source).map_err(|e| ErrorReply::new(ErrorCode::BadScenario, e.to_string()))?;
        let per_env = scenario.cost();
        let steps = per_env.physics_steps_per_control_step.saturating_mul(n as u64);
        if steps > self.limits.max_step_cost {
            return Err(ErrorReply::new(
                ErrorCode::Limit,
                format!(
                    "{n} envs x {} physics steps per control step = {steps} physics steps per step request, \
                     over this server's limit of {}; use fewer envs or a coarser plant",
                    per_env.physics_steps_per_control_step, self.limits.max_step_cost
                ),
            ));
        }
        let bytes = per_env.bytes_per_env.saturating_mul(n as u64);
        if bytes > MAX_HANDLE_BYTES {
            return Err(ErrorReply::new(
                ErrorCode::Limit,
                format!(
                    "{n} envs x {} bytes each = {bytes} bytes, over the limit of {MAX_HANDLE_BYTES} bytes per handle; \
                     use fewer envs, a shorter latency or fewer random-trajectory terms",
                    per_env.bytes_per_env
                ),
            ));
        }
        let scenario = Arc::new(scenario);
        let (viewers, viewer_status) = match sink {
            None => (view::Viewers::default(), String::new()),
            Some((sink, slot)) => {
                let view = view::ViewRequest {
                    sink: &sink,
                    spec: &req.viewer,
                    envs: &req.view_envs,
                    run: &req.view_run,
                    recording_id: &req.recording_id,
                };
                view::open(&view, &scenario, n, slot)
                    .map_err(|e| ErrorReply::new(ErrorCode::Malformed, format!("{e:#}")))?
            }
        };
        let batch = TrackEnvBatch::new(scenario.clone(), n, req.seed, autoreset);
        let reply_tail = MakeReply {
            handle: 0,
            num_envs: n as u32,
            observation: space(observation_space(scenario.env())),
            action: space(action_space(scenario.env().action_mode)),
            privileged_names: PRIVILEGED_NAMES.map(String::from).into(),
            control_dt: 1.0 / scenario.control_hz(),
            max_episode_steps: scenario.total_steps() as u64,
            warmup_steps: scenario.warmup_steps() as u64,
            scenario_name: scenario.name().to_string(),
            action_mode: match scenario.env().action_mode {
                ActionMode::Residual => "residual",
                ActionMode::Ctbr => "ctbr",
                ActionMode::None => "none",
            }
            .into(),
            autoreset: req.autoreset,
            viewer_status,
            warnings: scenario.warnings().iter().map(|w| w.to_string()).collect(),
        };
        let handle = self.registry.insert(
            req.client_id,
            Handle { batch, out: BatchOutput::default(), viewers, frames: render::Frames::default() },
            capacity,
            steps,
        );
        Ok(encode(&MakeReply { handle, ..reply_tail }))
    }

    fn with_handle(&self, id: HandleId, f: impl FnOnce(&mut Handle) -> Reply) -> Reply {
        let entry = self.registry.get(id).ok_or_else(|| unknown_handle(id))?;
        let mut h = lock(&entry.handle);
        f(&mut h)
    }

    fn reset(&self, payload: &[u8]) -> Reply {
        let req: ResetRequest = decode_request(payload).map_err(decode_err)?;
        self.with_handle(req.handle, |h| {
            let seeds = (!req.seeds.is_empty()).then_some(req.seeds.as_slice());
            let mask: Option<Vec<bool>> = (!req.mask.is_empty()).then(|| req.mask.iter().map(|m| *m != 0).collect());
            let Handle { batch, out, viewers, frames } = h;
            batch.reset(seeds, mask.as_deref(), out).map_err(env_err)?;
            frames.after(batch, out);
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
        self.with_handle(req.handle, |h| step_locked(h, &req.actions))
    }

    /// Answers a request at once if it is small and bounded: a `hello`, or a step of a handle
    /// whose step costs at most [`INLINE_MAX_STEP_COST`] physics steps, is not viewed, and is not
    /// busy (its lock is free). `None`: hand the request to a blocking thread (`handle`).
    /// Never waits on a lock that a step may hold, and does no I/O.
    pub fn handle_inline(&self, op: Operation, payload: &[u8]) -> Option<Reply> {
        if payload.len() > INLINE_MAX_PAYLOAD {
            return None;
        }
        match op {
            Operation::Hello => Some(self.hello(payload)),
            Operation::Step => self.step_inline(payload),
            Operation::Make | Operation::Reset | Operation::Close | Operation::Render => None,
        }
    }

    fn step_inline(&self, payload: &[u8]) -> Option<Reply> {
        let req: StepRequest = match decode_request(payload) {
            Ok(req) => req,
            Err(e) => return Some(Err(decode_err(e))),
        };
        let Some(entry) = self.registry.get(req.handle) else { return Some(Err(unknown_handle(req.handle))) };
        if entry.step_cost > INLINE_MAX_STEP_COST {
            return None;
        }
        let mut h = match entry.handle.try_lock() {
            Ok(h) => h,
            Err(TryLockError::Poisoned(poisoned)) => poisoned.into_inner(),
            Err(TryLockError::WouldBlock) => return None,
        };
        // A viewer logs over the network or to a file: not here.
        if !h.viewers.is_empty() {
            return None;
        }
        Some(step_locked(&mut h, &req.actions))
    }

    fn render(&self, payload: &[u8]) -> Reply {
        let req: RenderRequest = decode_request(payload).map_err(decode_err)?;
        let camera = render::camera(req.camera).map_err(|e| ErrorReply::new(ErrorCode::Malformed, e))?;
        self.with_handle(req.handle, |h| {
            let Handle { batch, frames, .. } = h;
            let rgb = frames
                .draw(batch, req.env as usize, req.width, req.height, camera)
                .map_err(|e| ErrorReply::new(ErrorCode::Malformed, e))?;
            Ok(encode(&RenderReply { width: req.width, height: req.height, rgb: Cow::Borrowed(rgb) }))
        })
    }

    fn close(&self, payload: &[u8]) -> Reply {
        let req: CloseRequest = decode_request(payload).map_err(decode_err)?;
        Ok(encode(&CloseReply { closed: u8::from(self.registry.remove(req.handle)) }))
    }
}

fn unknown_handle(id: HandleId) -> ErrorReply {
    ErrorReply::new(
        ErrorCode::UnknownHandle,
        format!("no environment handle {id:032x}: never made, closed, freed, or made on another server"),
    )
}

fn step_locked(h: &mut Handle, actions: &[f32]) -> Reply {
    let Handle { batch, out, viewers, frames } = h;
    batch.step(actions, out).map_err(env_err)?;
    frames.after(batch, out);
    if !viewers.is_empty()
        && let Err(e) = view::after_step(viewers, batch, out)
    {
        stop_viewing(viewers, e);
    }
    Ok(batch_reply(batch, out))
}

fn batch_reply(batch: &TrackEnvBatch, out: &BatchOutput) -> Vec<u8> {
    // Only same-step autoreset has final observations; elsewhere they would be all zeros and,
    // at 1024 envs, 40 % of the reply.
    let same_step = batch.autoreset() == AutoresetMode::SameStep;
    let (final_obs, final_mask): (&[f32], &[u8]) =
        if same_step { (&out.final_obs, &out.final_mask) } else { (&[], &[]) };
    BatchReply {
        num_envs: batch.len() as u32,
        obs_len: batch.observation_len() as u32,
        obs: Cow::Borrowed(&out.obs),
        reward: Cow::Borrowed(&out.reward),
        terminated: Cow::Borrowed(&out.terminated),
        truncated: Cow::Borrowed(&out.truncated),
        t: Cow::Borrowed(&out.t),
        e_p: Cow::Borrowed(&out.e_p),
        ref_speed: Cow::Borrowed(&out.ref_speed),
        crash: Cow::Borrowed(&out.crash),
        privileged: Cow::Borrowed(&out.privileged),
        command: Cow::Borrowed(&out.command),
        final_obs: Cow::Borrowed(final_obs),
        final_mask: Cow::Borrowed(final_mask),
        reset_mask: Cow::Borrowed(&out.reset_mask),
    }
    .to_bytes()
}

#[cfg(test)]
mod tests {
    use std::sync::Barrier;
    use std::time::Duration;

    use quadzen_protocol::{HelloReply, decode};

    use super::*;

    #[test]
    fn the_cores_crash_codes_are_the_wires() {
        // The core writes the codes into the batch's column; the wire's enum names them.
        let snake = |c: quadzen_sim::Crash| {
            let debug = format!("{c:?}");
            debug.chars().enumerate().fold(String::new(), |mut s, (i, ch)| {
                if ch.is_uppercase() && i > 0 {
                    s.push('_');
                }
                s.push(ch.to_ascii_lowercase());
                s
            })
        };
        for c in quadzen_sim::Crash::ALL {
            let wire = quadzen_protocol::Crash::from_code(c.code()).map(|w| w.name());
            assert_eq!(wire, Some(snake(c).as_str()), "{c:?}");
        }
        assert_eq!(quadzen_protocol::Crash::None.code(), 0);
        assert_eq!(quadzen_protocol::Crash::ALL.len(), quadzen_sim::Crash::ALL.len() + 1);
    }

    fn make_request(num_envs: u32, viewer: &str) -> Vec<u8> {
        encode(&MakeRequest {
            version: PROTOCOL_VERSION,
            client_id: "client-a".into(),
            scenario: "hover".into(),
            inline: 0,
            overrides_json: String::new(),
            num_envs,
            seed: 0,
            autoreset: 0,
            viewer: viewer.into(),
            view_envs: vec![],
            view_run: String::new(),
            recording_id: String::new(),
        })
    }

    fn server(limits: Limits) -> Server {
        Server::new(limits, ViewerPolicy::default())
    }

    fn handle_of(reply: &[u8]) -> HandleId {
        decode::<MakeReply>(reply).expect("make reply").handle
    }

    #[test]
    fn a_make_reply_carries_what_will_not_fly_and_a_start_underground_is_refused() {
        let s = server(Limits::default());
        let reply = s.handle(Operation::Make, &make_request(1, "")).expect("made");
        assert!(decode::<MakeReply>(&reply).expect("make reply").warnings.is_empty());
        let with = |overrides: &str| {
            let mut req: MakeRequest = quadzen_protocol::decode_request(&make_request(1, "")).expect("request");
            req.overrides_json = overrides.into();
            s.handle(Operation::Make, &encode(&req))
        };
        let reply = with(r#"{"controller": {"mass": 0.2}}"#).expect("a legal scenario is made");
        let warnings = decode::<MakeReply>(&reply).expect("make reply").warnings;
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(warnings[0].starts_with("`controller.mass` = 0.2: "), "{warnings:?}");
        let e = with(r#"{"initial": {"position": [0.0, 0.0, -2.5]}, "crash": {"max_position_error": 3.0}}"#)
            .expect_err("a start below the ground is refused");
        assert_eq!(e.code, ErrorCode::BadScenario.code(), "{e:?}");
        assert!(e.message.contains("`initial.position[2]`") && e.message.contains("crash.ground_z"), "{e:?}");
    }

    #[test]
    fn handles_are_random_128_bit_ids() {
        let s = server(Limits::default());
        let a = handle_of(&s.handle(Operation::Make, &make_request(1, "")).expect("made"));
        let b = handle_of(&s.handle(Operation::Make, &make_request(1, "")).expect("made"));
        assert_ne!(a, b);
        // Counting ids (1, 2, 3...) would leave the high 64 bits zero.
        assert!(a >> 64 != 0 || b >> 64 != 0, "{a:x} {b:x}");
        let step = encode(&StepRequest { version: PROTOCOL_VERSION, handle: a ^ 1, actions: vec![0.0; 4] });
        assert_eq!(s.handle(Operation::Step, &step).expect_err("a neighbouring id is no handle").code, 3);
    }

    #[test]
    fn the_env_limit_holds_under_concurrent_makes() {
        let s = Arc::new(server(Limits { max_envs_per_handle: 10, max_envs_total: 40, ..Limits::default() }));
        let start = Arc::new(Barrier::new(16));
        let threads: Vec<_> = (0..16)
            .map(|_| {
                let (s, start) = (s.clone(), start.clone());
                std::thread::spawn(move || {
                    start.wait();
                    s.handle(Operation::Make, &make_request(10, "")).is_ok()
                })
            })
            .collect();
        let made = threads.into_iter().map(|t| t.join().expect("no panic")).filter(|&ok| ok).count();
        assert_eq!(made, 4, "exactly 40 / 10 makes fit");
        assert_eq!(s.registry.envs_in_use(), 40);
    }

    #[test]
    fn refused_and_closed_handles_give_their_envs_back() {
        let s = server(Limits { max_envs_per_handle: 10, max_envs_total: 10, ..Limits::default() });
        let bad = encode(&MakeRequest {
            scenario: "no-such-scenario".into(),
            ..decode::<MakeRequest>(&make_request(10, "")).expect("request")
        });
        assert_eq!(s.handle(Operation::Make, &bad).expect_err("refused").code, ErrorCode::BadScenario as u16);
        assert_eq!(s.registry.envs_in_use(), 0);
        let h = handle_of(&s.handle(Operation::Make, &make_request(10, "")).expect("made"));
        assert_eq!(s.handle(Operation::Make, &make_request(1, "")).expect_err("full").code, ErrorCode::Limit as u16);
        s.handle(Operation::Close, &encode(&CloseRequest { version: PROTOCOL_VERSION, handle: h })).expect("closed");
        assert_eq!(s.registry.envs_in_use(), 0);
        s.handle(Operation::Make, &make_request(10, "")).expect("room again");
    }

    #[test]
    fn nothing_but_the_handles_own_requests_waits_on_a_stepping_handle() {
        let s = Arc::new(server(Limits::default()));
        let h = handle_of(&s.handle(Operation::Make, &make_request(1, "")).expect("made"));
        let entry = s.registry.get(h).expect("entry");
        // Hold the handle's lock, as a long step does, while the others run.
        let guard = lock(&entry.handle);
        let (tx, rx) = std::sync::mpsc::channel();
        let worker = {
            let s = s.clone();
            std::thread::spawn(move || {
                let hello = s.handle(Operation::Hello, &encode(&Hello { version: PROTOCOL_VERSION })).expect("hello");
                let live = decode::<HelloReply>(&hello).expect("hello reply").live_envs;
                let other = handle_of(&s.handle(Operation::Make, &make_request(2, "")).expect("made"));
                s.handle(Operation::Close, &encode(&CloseRequest { version: PROTOCOL_VERSION, handle: other }))
                    .expect("closed");
                s.registry.remove_idle(Duration::from_secs(600));
                s.registry.remove_client("someone-else");
                s.handle(Operation::Close, &encode(&CloseRequest { version: PROTOCOL_VERSION, handle: h }))
                    .expect("closing the stepping handle does not wait for its step");
                tx.send(live).expect("send");
            })
        };
        let live = rx.recv_timeout(Duration::from_secs(10)).expect("no request waited on the held handle");
        assert_eq!(live, 1);
        drop(guard);
        worker.join().expect("no panic");
    }

    #[test]
    fn viewers_from_the_network_stay_inside_the_policy() {
        let s = server(Limits::default());
        for (viewer, code) in [
            ("spawn", ErrorCode::Forbidden),
            ("save=a.rrd", ErrorCode::Forbidden),
            ("save=/etc/passwd", ErrorCode::Forbidden),
            ("connect=rerun+http://192.0.2.1:9876/proxy", ErrorCode::Forbidden),
            ("nonsense", ErrorCode::Malformed),
        ] {
            let err = s.handle(Operation::Make, &make_request(1, viewer)).expect_err(viewer);
            assert_eq!(err.code, code as u16, "{viewer}: {}", err.message);
        }
        assert_eq!(s.registry.envs_in_use(), 0, "refused makes hold nothing");
    }

    #[test]
    fn oversized_fields_and_echoed_input_are_capped() {
        let s = server(Limits::default());
        let base = decode::<MakeRequest>(&make_request(1, "")).expect("request");
        let huge = encode(&MakeRequest { overrides_json: "x".repeat(MAX_OVERRIDES_BYTES + 1), ..base.clone() });
        assert_eq!(s.handle(Operation::Make, &huge).expect_err("too large").code, ErrorCode::TooLarge as u16);
        // A bad value just under the cap: the error names it but does not echo all of it.
        let bad = format!(r#"{{"plant": {{"latency": "{}"}}}}"#, "y".repeat(MAX_OVERRIDES_BYTES - 100));
        let err = s.handle(Operation::Make, &encode(&MakeRequest { overrides_json: bad, ..base })).expect_err("bad");
        assert_eq!(err.code, ErrorCode::BadScenario as u16);
        assert!(err.message.len() <= quadzen_protocol::MAX_ERROR_MESSAGE_BYTES, "{}", err.message.len());
    }

    #[test]
    fn render_draws_a_bounded_frame_of_an_existing_env() {
        let s = server(Limits::default());
        let h = handle_of(&s.handle(Operation::Make, &make_request(2, "")).expect("made"));
        let ask = |env: u32, width: u32, height: u32, camera: u8| {
            let req = RenderRequest { version: PROTOCOL_VERSION, handle: h, env, width, height, camera };
            s.handle(Operation::Render, &encode(&req))
        };
        let frame = decode::<quadzen_protocol::RenderReply>(&ask(1, 64, 48, 0).expect("a frame")).expect("reply");
        assert_eq!((frame.width, frame.height, frame.rgb.len()), (64, 48, 64 * 48 * 3));
        for (env, width, height, camera, what) in
            [(2, 64, 48, 0, "env 2"), (0, 4096, 48, 0, "4096"), (0, 8, 8, 0, "8"), (0, 64, 48, 7, "camera = 7")]
        {
            let err = ask(env, width, height, camera).expect_err(what);
            assert_eq!(err.code, ErrorCode::Malformed as u16, "{what}: {}", err.message);
            assert!(err.message.contains(what), "{what}: {}", err.message);
        }
    }

    #[test]
    fn only_small_free_steps_and_hellos_are_answered_inline() {
        let s = server(Limits::default());
        let hello = encode(&Hello { version: PROTOCOL_VERSION });
        assert!(matches!(s.handle_inline(Operation::Hello, &hello), Some(Ok(_))));
        assert!(s.handle_inline(Operation::Make, &make_request(1, "")).is_none(), "a make builds a scenario");
        let step = |h: HandleId, n: usize| {
            encode(&StepRequest { version: PROTOCOL_VERSION, handle: h, actions: vec![0.0; 4 * n] })
        };
        // hover: one env costs a few physics steps, 64 envs far more than the inline cap.
        let small = handle_of(&s.handle(Operation::Make, &make_request(1, "")).expect("made"));
        let large = handle_of(&s.handle(Operation::Make, &make_request(64, "")).expect("made"));
        assert!(s.registry.get(small).expect("entry").step_cost <= INLINE_MAX_STEP_COST);
        assert!(s.registry.get(large).expect("entry").step_cost > INLINE_MAX_STEP_COST);
        let inline = s.handle_inline(Operation::Step, &step(small, 1)).expect("answered inline").expect("stepped");
        let blocking = s.handle(Operation::Step, &step(small, 1)).expect("stepped");
        assert_eq!(inline.len(), blocking.len());
        assert!(s.handle_inline(Operation::Step, &step(large, 64)).is_none(), "a large step goes to a thread");
        // Errors of small requests are answered inline too.
        let err = s.handle_inline(Operation::Step, &step(small ^ 1, 1)).expect("inline").expect_err("no such handle");
        assert_eq!(err.code, ErrorCode::UnknownHandle as u16);
        let err = s.handle_inline(Operation::Step, &step(small, 2)).expect("inline").expect_err("two envs' actions");
        assert_eq!(err.code, ErrorCode::BadAction as u16);
        // A busy handle is never waited on here.
        let entry = s.registry.get(small).expect("entry");
        let guard = lock(&entry.handle);
        assert!(s.handle_inline(Operation::Step, &step(small, 1)).is_none(), "its lock is held: not here");
        drop(guard);
        // Nor is a request too long to decode cheaply.
        let mut long = step(small, 1);
        long.resize(INLINE_MAX_PAYLOAD + 1, 0);
        assert!(s.handle_inline(Operation::Step, &long).is_none());
    }

    #[test]
    fn a_step_over_the_cost_cap_is_refused_at_make() {
        let s = server(Limits { max_step_cost: 100, ..Limits::default() });
        let err = s.handle(Operation::Make, &make_request(64, "")).expect_err("too costly");
        assert_eq!(err.code, ErrorCode::Limit as u16);
        assert!(err.message.contains("physics steps per step request"), "{}", err.message);
        assert_eq!(s.registry.envs_in_use(), 0);
    }
}
