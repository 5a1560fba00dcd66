//! N environments stepped together, two by two (their plants share one SIMD kernel,
//! `Plant::advance_pair`) and in parallel (rayon) when N is large, writing into flat buffers
//! that a wire codec can send as they are.

use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::env::info::StepInfo;
use crate::env::track_env::{StepResult, TrackEnv};
use crate::scenario::Scenario;

/// Below this many envs a batch is stepped on the calling thread.
const PARALLEL_FROM: usize = 32;

/// What happens when an episode ends, as in Gymnasium's `AutoresetMode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutoresetMode {
    /// The step after an episode's end resets that env (its action is ignored, reward 0).
    #[default]
    NextStep,
    /// The ending step resets at once: its observation is the new episode's first, and the
    /// last observation of the old one goes in `final_obs`.
    SameStep,
    /// Ended envs must be reset with a mask before they are stepped again.
    Disabled,
}

/// A request that cannot be carried out; nothing was changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// The action array has the wrong length.
    #[error("actions: expected {expected} values ({num_envs} envs x 4), got {got}")]
    ActionShape {
        /// Values expected.
        expected: usize,
        /// Envs in the batch.
        num_envs: usize,
        /// Values received.
        got: usize,
    },
    /// An action value is NaN or infinite.
    #[error("actions: env {env}, element {element} is {value}; actions must be finite")]
    NonFinite {
        /// Env index.
        env: usize,
        /// Element index, 0..4.
        element: usize,
        /// The value.
        value: f32,
    },
    /// Autoreset is disabled and an ended env was stepped.
    #[error("env {env} has ended and autoreset is disabled; reset it (with a mask) before stepping")]
    NeedsReset {
        /// Env index.
        env: usize,
    },
    /// Wrong number of seeds.
    #[error("seeds: expected one per env ({expected}), got {got}")]
    SeedCount {
        /// Envs in the batch.
        expected: usize,
        /// Seeds received.
        got: usize,
    },
    /// Wrong reset-mask length.
    #[error("reset mask: expected {expected} entries, got {got}")]
    MaskLength {
        /// Envs in the batch.
        expected: usize,
        /// Entries received.
        got: usize,
    },
}

/// Output buffers of a batch, one row per env; flat and little-endian friendly.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BatchOutput {
    /// Observations, N x obs_len.
    pub obs: Vec<f32>,
    /// Rewards, N.
    pub reward: Vec<f32>,
    /// 1 where the episode ended by a crash.
    pub terminated: Vec<u8>,
    /// 1 where the episode reached its end.
    pub truncated: Vec<u8>,
    /// Simulated time, N.
    pub t: Vec<f32>,
    /// True |E_p|, N.
    pub e_p: Vec<f32>,
    /// The reference's speed |v_ref|, m/s, N (see `StepInfo::ref_speed`).
    pub ref_speed: Vec<f32>,
    /// Crash code, N (see `StepInfo::crash`).
    pub crash: Vec<u8>,
    /// Privileged truth, N x 10.
    pub privileged: Vec<f32>,
    /// The rate command applied in the step, N x 4 (see `StepInfo::command`; zero on reset).
    pub command: Vec<f32>,
    /// SAME_STEP: last observation of the ended episode, N x obs_len (zero elsewhere).
    pub final_obs: Vec<f32>,
    /// 1 where `final_obs` holds an ended episode's last observation.
    pub final_mask: Vec<u8>,
    /// 1 where this call reset the env (autoreset or reset mask).
    pub reset_mask: Vec<u8>,
}

#[derive(Debug, Clone, Copy, Default)]
struct EnvOut {
    result: StepResult,
    ended: bool,
    reset: bool,
}

/// Bytes one env with an observation of `obs_len` values holds in a batch and in its
/// `BatchOutput`, besides its own heap (`TrackEnv`, its scratch entry and `ended` flag,
/// `obs` and `final_obs`, and one entry of every per-env column).
pub(crate) fn batch_bytes_per_env(obs_len: usize) -> usize {
    use std::mem::size_of;
    // obs, final_obs, reward, t, e_p, ref_speed, privileged, command
    let f32s = 2 * obs_len + 1 + 1 + 1 + 1 + 10 + 4;
    let u8s = 6; // terminated, truncated, crash, final_mask, reset_mask, and the batch's `ended`
    size_of::<TrackEnv>() + size_of::<EnvOut>() + f32s * size_of::<f32>() + u8s
}

/// N environments over one scenario.
#[derive(Debug)]
pub struct TrackEnvBatch {
    envs: Vec<TrackEnv>,
    autoreset: AutoresetMode,
    ended: Vec<bool>,
    obs_len: usize,
    /// Per pair of envs (`step_pair`); the last holds one env when N is odd.
    scratch: Vec<[EnvOut; 2]>,
}

impl TrackEnvBatch {
    /// `num_envs` envs; env i's episode stream is seeded with `seed + i`.
    pub fn new(scenario: Arc<Scenario>, num_envs: usize, seed: u64, autoreset: AutoresetMode) -> Self {
        let envs: Vec<TrackEnv> =
            (0..num_envs).map(|i| TrackEnv::new(scenario.clone(), seed.wrapping_add(i as u64))).collect();
        let obs_len = envs.first().map_or(0, TrackEnv::observation_len);
        Self { envs, autoreset, ended: vec![false; num_envs], obs_len, scratch: Vec::new() }
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether the batch has no envs.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Observation length per env.
    pub fn observation_len(&self) -> usize {
        self.obs_len
    }

    /// The envs (for viewers and tests).
    pub fn envs(&self) -> &[TrackEnv] {
        &self.envs
    }

    /// The autoreset mode.
    pub fn autoreset(&self) -> AutoresetMode {
        self.autoreset
    }

    fn prepare(&self, out: &mut BatchOutput) {
        let n = self.envs.len();
        let d = self.obs_len;
        out.obs.resize(n * d, 0.0);
        out.reward.resize(n, 0.0);
        out.terminated.resize(n, 0);
        out.truncated.resize(n, 0);
        out.t.resize(n, 0.0);
        out.e_p.resize(n, 0.0);
        out.ref_speed.resize(n, 0.0);
        out.crash.resize(n, 0);
        out.privileged.resize(n * 10, 0.0);
        out.command.resize(n * 4, 0.0);
        out.final_obs.resize(n * d, 0.0);
        out.final_mask.resize(n, 0);
        out.reset_mask.resize(n, 0);
    }

    /// Resets the envs where `mask` is true (all without a mask). `seeds`, one per env,
    /// restart the episode streams of the envs reset.
    pub fn reset(
        &mut self,
        seeds: Option<&[u64]>,
        mask: Option<&[bool]>,
        out: &mut BatchOutput,
    ) -> Result<(), EnvError> {
        let n = self.envs.len();
        if let Some(s) = seeds
            && s.len() != n
        {
            return Err(EnvError::SeedCount { expected: n, got: s.len() });
        }
        if let Some(m) = mask
            && m.len() != n
        {
            return Err(EnvError::MaskLength { expected: n, got: m.len() });
        }
        self.prepare(out);
        for i in 0..n {
            let selected = mask.is_none_or(|m| m[i]);
            out.reset_mask[i] = u8::from(selected);
            out.final_mask[i] = 0;
            out.reward[i] = 0.0;
            out.terminated[i] = 0;
            out.truncated[i] = 0;
            if selected {
                let d = self.obs_len;
                let info = self.envs[i].reset(seeds.map(|s| s[i]), &mut out.obs[i * d..(i + 1) * d]);
                self.ended[i] = false;
                write_info(out, i, &info);
            }
        }
        Ok(())
    }

    /// Steps every env with its row of `actions` (N x 4). Checks everything before changing
    /// anything, so an error leaves the batch as it was.
    pub fn step(&mut self, actions: &[f32], out: &mut BatchOutput) -> Result<(), EnvError> {
        let n = self.envs.len();
        if actions.len() != 4 * n {
            return Err(EnvError::ActionShape { expected: 4 * n, num_envs: n, got: actions.len() });
        }
        if let Some((k, v)) = actions.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::NonFinite { env: k / 4, element: k % 4, value: *v });
        }
        if self.autoreset == AutoresetMode::Disabled
            && let Some(env) = self.ended.iter().position(|e| *e)
        {
            return Err(EnvError::NeedsReset { env });
        }
        self.prepare(out);
        let d = self.obs_len;
        let mode = self.autoreset;
        // Envs go in pairs, whose plants step in lockstep (`TrackEnv::step_pair`).
        if n >= PARALLEL_FROM {
            self.envs
                .par_chunks_mut(2)
                .zip(self.ended.par_chunks_mut(2))
                .zip(out.obs.par_chunks_mut(2 * d).zip(out.final_obs.par_chunks_mut(2 * d)))
                .zip(actions.par_chunks(8))
                .map(|(((envs, ended), (obs, fin)), a)| step_pair(mode, envs, ended, obs, fin, a))
                .collect_into_vec(&mut self.scratch);
        } else {
            let pairs = self
                .envs
                .chunks_mut(2)
                .zip(self.ended.chunks_mut(2))
                .zip(out.obs.chunks_mut(2 * d).zip(out.final_obs.chunks_mut(2 * d)))
                .zip(actions.chunks(8));
            self.scratch.clear();
            self.scratch
                .extend(pairs.map(|(((envs, ended), (obs, fin)), a)| step_pair(mode, envs, ended, obs, fin, a)));
        }
        for (i, r) in self.scratch.iter().flatten().take(n).enumerate() {
            out.reward[i] = r.result.reward;
            out.terminated[i] = u8::from(r.result.terminated);
            out.truncated[i] = u8::from(r.result.truncated);
            out.final_mask[i] = u8::from(r.ended);
            out.reset_mask[i] = u8::from(r.reset);
            if !r.ended {
                out.final_obs[i * d..(i + 1) * d].fill(0.0);
            }
            write_info(out, i, &r.result.info);
        }
        Ok(())
    }
}

/// Two envs' steps (or the last env's, when N is odd) under the autoreset `mode`, as
/// `step_one` of each: in lockstep when both step, one by one when one of them resets.
fn step_pair(
    mode: AutoresetMode,
    envs: &mut [TrackEnv],
    ended: &mut [bool],
    obs: &mut [f32],
    final_obs: &mut [f32],
    actions: &[f32],
) -> [EnvOut; 2] {
    let d = obs.len() / envs.len();
    let resets = mode == AutoresetMode::NextStep && ended.iter().any(|e| *e);
    match (envs, ended) {
        ([x, y], [ended_x, ended_y]) if !resets => {
            let ((obs_x, obs_y), (fin_x, fin_y)) = (obs.split_at_mut(d), final_obs.split_at_mut(d));
            let (a_x, a_y) = (row(actions, 0), row(actions, 1));
            let [r_x, r_y] = TrackEnv::step_pair(x, y, [&a_x, &a_y], [&mut *obs_x, &mut *obs_y]);
            [after_step(mode, x, ended_x, obs_x, fin_x, r_x), after_step(mode, y, ended_y, obs_y, fin_y, r_y)]
        }
        (envs, ended) => {
            let mut out = [EnvOut::default(); 2];
            let items = envs.iter_mut().zip(ended.iter_mut()).zip(obs.chunks_mut(d).zip(final_obs.chunks_mut(d)));
            for (k, ((env, ended), (obs, fin))) in items.enumerate() {
                out[k] = step_one(mode, env, ended, obs, fin, &row(actions, k));
            }
            out
        }
    }
}

/// Row `k` of N x 4 actions.
fn row(actions: &[f32], k: usize) -> [f32; 4] {
    std::array::from_fn(|i| actions[4 * k + i])
}

/// One env's step under the autoreset `mode`; `ended` carries "the last step ended it".
fn step_one(
    mode: AutoresetMode,
    env: &mut TrackEnv,
    ended: &mut bool,
    obs: &mut [f32],
    final_obs: &mut [f32],
    a: &[f32; 4],
) -> EnvOut {
    if mode == AutoresetMode::NextStep && *ended {
        let info = env.reset(None, obs);
        *ended = false;
        return EnvOut { result: StepResult { info, ..StepResult::default() }, ended: false, reset: true };
    }
    let result = env.step(a, obs);
    after_step(mode, env, ended, obs, final_obs, result)
}

/// What follows an env's step: the same-step autoreset, or "ended" for the next one.
fn after_step(
    mode: AutoresetMode,
    env: &mut TrackEnv,
    ended: &mut bool,
    obs: &mut [f32],
    final_obs: &mut [f32],
    result: StepResult,
) -> EnvOut {
    let done = result.terminated || result.truncated;
    if mode == AutoresetMode::SameStep && done {
        final_obs.copy_from_slice(obs);
        let info = env.reset(None, obs);
        // The step's own flags, reward and applied command stay; the rest of its info
        // describes the new episode.
        let info = StepInfo { command: result.info.command, ..info };
        return EnvOut { result: StepResult { info, ..result }, ended: true, reset: true };
    }
    *ended = done;
    EnvOut { result, ended: false, reset: false }
}

fn write_info(out: &mut BatchOutput, i: usize, info: &StepInfo) {
    out.t[i] = info.t;
    out.e_p[i] = info.e_p;
    out.ref_speed[i] = info.ref_speed;
    out.crash[i] = info.crash;
    out.privileged[i * 10..(i + 1) * 10].copy_from_slice(&info.privileged);
    out.command[i * 4..(i + 1) * 4].copy_from_slice(&info.command);
}
