//! Requests and replies. Field order is the wire order; do not reorder without bumping
//! `PROTOCOL_VERSION`. Every request starts with `version`.

use std::borrow::Cow;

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
    /// An [`Autoreset`](crate::Autoreset) code.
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
    /// The first steps of an episode, its warm-up, which the paper's E_a (P (39)) leaves out:
    /// E_a is over steps `warmup_steps..max_episode_steps`.
    pub warmup_steps: u64,
    /// The scenario's name.
    pub scenario_name: String,
    /// `residual`, `ctbr` or `none`.
    pub action_mode: String,
    /// The [`Autoreset`](crate::Autoreset) code, as requested.
    pub autoreset: u8,
    /// Empty, or why the requested viewer is not receiving (the envs run regardless).
    pub viewer_status: String,
    /// What is legal in the scenario but will not fly as asked, one sentence each naming the
    /// key, its value and why (`docs/scenarios.md#what-cannot-fly`); empty for a scenario that
    /// can. The envs are made regardless.
    pub warnings: Vec<String>,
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

/// `reset` and `step` reply: every array has one row per env. The server encodes it over
/// borrowed arrays (`Cow::Borrowed`), so a reply is written without copying them first;
/// decoding gives owned ones.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BatchReply<'a> {
    /// Number of envs N.
    pub num_envs: u32,
    /// Observation length D.
    pub obs_len: u32,
    /// N x D observations.
    pub obs: Cow<'a, [f32]>,
    /// N rewards (0 on reset).
    pub reward: Cow<'a, [f32]>,
    /// N flags: crashed.
    pub terminated: Cow<'a, [u8]>,
    /// N flags: reached the scenario's end.
    pub truncated: Cow<'a, [u8]>,
    /// N simulated times, s.
    pub t: Cow<'a, [f32]>,
    /// N true position errors |E_p|, m.
    pub e_p: Cow<'a, [f32]>,
    /// N reference speeds |v_ref| at `t`, m/s.
    pub ref_speed: Cow<'a, [f32]>,
    /// N [`Crash`](crate::Crash) codes.
    pub crash: Cow<'a, [u8]>,
    /// N x P privileged truth (`MakeReply::privileged_names`).
    pub privileged: Cow<'a, [f32]>,
    /// N x 4 rate commands applied in the step: c_cmd (m/s^2), w_des x, y, z (rad/s), after
    /// the action mapping, in every action mode. Zero where the env was reset without a step;
    /// in same-step autoreset an ending env's row is the ending step's command.
    pub command: Cow<'a, [f32]>,
    /// N x D last observations of episodes that ended this step, in same-step autoreset;
    /// empty in the other modes.
    pub final_obs: Cow<'a, [f32]>,
    /// N flags: `final_obs` row is valid (same-step autoreset; empty otherwise).
    pub final_mask: Cow<'a, [u8]>,
    /// N flags: the env was reset by this request.
    pub reset_mask: Cow<'a, [u8]>,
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
    /// A [`Camera`](crate::Camera) code.
    pub camera: u8,
}

/// `render` reply: an RGB frame. The server encodes it over the borrowed frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderReply<'a> {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Height x width x 3 bytes, row-major RGB. Written as bytes (a u64 length, then the
    /// bytes: the same encoding as a sequence) in one write, not one call per byte: a frame
    /// is most of a megabyte.
    #[serde(serialize_with = "serde_bytes::serialize", deserialize_with = "owned_bytes")]
    pub rgb: Cow<'a, [u8]>,
}

/// Bytes decoded into an owned buffer, so that a decoded reply outlives its payload.
fn owned_bytes<'de, 'a, D: serde::Deserializer<'de>>(d: D) -> Result<Cow<'a, [u8]>, D::Error> {
    serde_bytes::ByteBuf::deserialize(d).map(|b| Cow::Owned(b.into_vec()))
}

impl BatchReply<'_> {
    /// The reply's bytes, exactly as [`encode`](crate::encode) writes them, with each column
    /// copied as one block of little-endian values rather than one serde call per element: at
    /// 1024 envs that is most of the cost of a reply.
    pub fn to_bytes(&self) -> Vec<u8> {
        let f32s = [
            &self.obs,
            &self.reward,
            &self.t,
            &self.e_p,
            &self.ref_speed,
            &self.privileged,
            &self.command,
            &self.final_obs,
        ];
        let u8s = [&self.terminated, &self.truncated, &self.crash, &self.final_mask, &self.reset_mask];
        let len =
            8 + f32s.iter().map(|c| 8 + 4 * c.len()).sum::<usize>() + u8s.iter().map(|c| 8 + c.len()).sum::<usize>();
        let mut out = Vec::with_capacity(len);
        out.extend_from_slice(&self.num_envs.to_le_bytes());
        out.extend_from_slice(&self.obs_len.to_le_bytes());
        // Wire order (the struct's).
        put_f32s(&mut out, &self.obs);
        put_f32s(&mut out, &self.reward);
        put_u8s(&mut out, &self.terminated);
        put_u8s(&mut out, &self.truncated);
        put_f32s(&mut out, &self.t);
        put_f32s(&mut out, &self.e_p);
        put_f32s(&mut out, &self.ref_speed);
        put_u8s(&mut out, &self.crash);
        put_f32s(&mut out, &self.privileged);
        put_f32s(&mut out, &self.command);
        put_f32s(&mut out, &self.final_obs);
        put_u8s(&mut out, &self.final_mask);
        put_u8s(&mut out, &self.reset_mask);
        debug_assert_eq!(out.len(), len);
        out
    }
}

/// A sequence's length, as bincode writes it (u64, little-endian).
fn put_len(out: &mut Vec<u8>, len: usize) {
    out.extend_from_slice(&(len as u64).to_le_bytes());
}

fn put_f32s(out: &mut Vec<u8>, xs: &[f32]) {
    put_len(out, xs.len());
    let start = out.len();
    out.resize(start + 4 * xs.len(), 0);
    for (dst, x) in out[start..].chunks_exact_mut(4).zip(xs) {
        dst.copy_from_slice(&x.to_le_bytes());
    }
}

fn put_u8s(out: &mut Vec<u8>, xs: &[u8]) {
    put_len(out, xs.len());
    out.extend_from_slice(xs);
}
