//! Requests and replies. Field order is the wire order; do not reorder without bumping
//! `PROTOCOL_VERSION`. Every request starts with `version`.

use serde::{Deserialize, Serialize};

/// `hello` request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Protocol version of the client.
    pub version: u32,
}

/// `hello` reply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HelloReply {
    /// The server's protocol version.
    pub protocol_version: u32,
    /// The server's software version.
    pub server_version: String,
    /// Identifies the exact build: a hash of the sources it was built from. A client that
    /// would start a server from a local binary refuses a running server of another build.
    pub build_id: String,
    /// Features, e.g. `autoreset:next_step`.
    pub capabilities: Vec<String>,
    /// Built-in scenario names.
    pub scenarios: Vec<String>,
    /// Environment handles alive on the server now.
    pub live_handles: u64,
    /// Environments alive on the server now, over all handles.
    pub live_envs: u64,
}

/// `make` request: N envs of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MakeRequest {
    /// Protocol version of the client.
    pub version: u32,
    /// The client's id; its liveliness token keeps the handle alive.
    pub client_id: String,
    /// A built-in scenario name, or inline TOML when `inline` is 1.
    pub scenario: String,
    /// 1 when `scenario` is TOML text.
    pub inline: u8,
    /// A JSON object merged over the scenario's tables (empty for none), e.g.
    /// `{"plant": {"latency": 0.02}, "env": {"action_mode": "ctbr"}}`.
    pub overrides_json: String,
    /// Number of envs, >= 1.
    pub num_envs: u32,
    /// Env i's episode stream starts from `seed + i`.
    pub seed: u64,
    /// 0 next-step, 1 same-step, 2 disabled.
    pub autoreset: u8,
    /// Where the server logs the viewed envs for rerun: empty (no viewing), `spawn`,
    /// `connect`, `connect=URL` or `save=PATH.rrd` (a path on the server's machine).
    pub viewer: String,
    /// Indices of the envs to view (empty with a viewer: env 0).
    pub view_envs: Vec<u32>,
    /// The `<run>` name of the viewed envs in the entity tree: empty for `env<i>`; otherwise
    /// 1 to 64 of `[A-Za-z0-9_.-]`, used as is for one viewed env and as `<view_run>-env<i>`
    /// for several.
    pub view_run: String,
    /// The rerun recording id of this handle's recording: empty for a fresh one. Handles that
    /// share an id log into one recording once their files are merged.
    pub recording_id: String,
}

/// A flat float32 Box space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaceSpec {
    /// Shape, e.g. `[31]`.
    pub shape: Vec<u32>,
    /// Always `float32`.
    pub dtype: String,
    /// Lower bounds (may be -inf).
    pub low: Vec<f32>,
    /// Upper bounds (may be +inf).
    pub high: Vec<f32>,
    /// One name per element.
    pub names: Vec<String>,
}

/// `make` reply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MakeReply {
    /// The handle for reset, step and close: 128 random bits, never reused, known only to the
    /// client that made it (it is the capability to use the envs).
    pub handle: u128,
    /// Number of envs.
    pub num_envs: u32,
    /// Observation space of one env.
    pub observation: SpaceSpec,
    /// Action space of one env.
    pub action: SpaceSpec,
    /// Names of the privileged-truth columns in every reply.
    pub privileged_names: Vec<String>,
    /// Control period, s.
    pub control_dt: f64,
    /// Steps until truncation.
    pub max_episode_steps: u64,
    /// The scenario's name.
    pub scenario_name: String,
    /// `residual`, `ctbr` or `none`.
    pub action_mode: String,
    /// The autoreset mode, as requested.
    pub autoreset: u8,
    /// Empty, or why the requested viewer is not receiving (the envs run regardless).
    pub viewer_status: String,
}

/// `reset` request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResetRequest {
    /// Protocol version of the client.
    pub version: u32,
    /// The handle.
    pub handle: u128,
    /// One seed per env, or empty to continue the episode streams.
    pub seeds: Vec<u64>,
    /// One flag per env (1 = reset), or empty to reset all.
    pub mask: Vec<u8>,
}

/// `step` request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRequest {
    /// Protocol version of the client.
    pub version: u32,
    /// The handle.
    pub handle: u128,
    /// N x 4 actions, row-major.
    pub actions: Vec<f32>,
}

/// `reset` and `step` reply: every array has one row per env.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BatchReply {
    /// Number of envs N.
    pub num_envs: u32,
    /// Observation length D.
    pub obs_len: u32,
    /// N x D observations.
    pub obs: Vec<f32>,
    /// N rewards (0 on reset).
    pub reward: Vec<f32>,
    /// N flags: crashed.
    pub terminated: Vec<u8>,
    /// N flags: reached the scenario's end.
    pub truncated: Vec<u8>,
    /// N simulated times, s.
    pub t: Vec<f32>,
    /// N true position errors |E_p|, m.
    pub e_p: Vec<f32>,
    /// N crash codes: 0 none, 1 ground, 2 box, 3 position error, 4 diverged.
    pub crash: Vec<u8>,
    /// N x P privileged truth (`MakeReply::privileged_names`).
    pub privileged: Vec<f32>,
    /// N x 4 rate commands applied in the step: c_cmd (m/s^2), w_des x, y, z (rad/s), after
    /// the action mapping, in every action mode. Zero where the env was reset without a step;
    /// in same-step autoreset an ending env's row is the ending step's command.
    pub command: Vec<f32>,
    /// N x D last observations of episodes that ended this step, in same-step autoreset;
    /// empty in the other modes.
    pub final_obs: Vec<f32>,
    /// N flags: `final_obs` row is valid (same-step autoreset; empty otherwise).
    pub final_mask: Vec<u8>,
    /// N flags: the env was reset by this request.
    pub reset_mask: Vec<u8>,
}

/// `close` request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CloseRequest {
    /// Protocol version of the client.
    pub version: u32,
    /// The handle.
    pub handle: u128,
}

/// `close` reply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CloseReply {
    /// 1 if the handle existed and was freed, 0 if it was already gone (closing is idempotent).
    pub closed: u8,
}

/// `render` request: one frame of one env, drawn on the server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderRequest {
    /// Protocol version of the client.
    pub version: u32,
    /// The handle.
    pub handle: u128,
    /// The env in the handle.
    pub env: u32,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// 0 chase camera, 1 fixed camera framing the whole reference.
    pub camera: u8,
}

/// `render` reply: an RGB frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderReply {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Height x width x 3 bytes, row-major RGB.
    pub rgb: Vec<u8>,
}

/// [`RenderReply`] over a borrowed frame, for encoding without copying it. Encodes to exactly
/// the same bytes.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RenderReplyRef<'a> {
    /// See [`RenderReply::width`].
    pub width: u32,
    /// See [`RenderReply::height`].
    pub height: u32,
    /// See [`RenderReply::rgb`].
    #[serde(serialize_with = "as_bytes")]
    pub rgb: &'a [u8],
}

/// A byte slice in one write rather than one call per byte (the same bytes in bincode: a u64
/// length, then the bytes); a frame is most of a megabyte.
fn as_bytes<S: serde::Serializer>(bytes: &&[u8], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_bytes(bytes)
}

/// [`BatchReply`] over borrowed arrays, for encoding without copying them first. Encodes to
/// exactly the same bytes.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BatchReplyRef<'a> {
    /// See [`BatchReply::num_envs`].
    pub num_envs: u32,
    /// See [`BatchReply::obs_len`].
    pub obs_len: u32,
    /// See [`BatchReply::obs`].
    pub obs: &'a [f32],
    /// See [`BatchReply::reward`].
    pub reward: &'a [f32],
    /// See [`BatchReply::terminated`].
    pub terminated: &'a [u8],
    /// See [`BatchReply::truncated`].
    pub truncated: &'a [u8],
    /// See [`BatchReply::t`].
    pub t: &'a [f32],
    /// See [`BatchReply::e_p`].
    pub e_p: &'a [f32],
    /// See [`BatchReply::crash`].
    pub crash: &'a [u8],
    /// See [`BatchReply::privileged`].
    pub privileged: &'a [f32],
    /// See [`BatchReply::command`].
    pub command: &'a [f32],
    /// See [`BatchReply::final_obs`].
    pub final_obs: &'a [f32],
    /// See [`BatchReply::final_mask`].
    pub final_mask: &'a [u8],
    /// See [`BatchReply::reset_mask`].
    pub reset_mask: &'a [u8],
}
