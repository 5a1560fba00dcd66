"""Flying one policy on one scenario over a set of seeds, one env per seed, stepped together."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from quadzen._transport import Connection
from quadzen.compare.policies import Policy, PolicyError
from quadzen.compare.recording import Recording
from quadzen.vector import TrackVectorEnv

F32 = npt.NDArray[np.float32]


@dataclass(frozen=True)
class FlightLog:
    """The log of one seed's episode (the server's ``Flight`` is what flies it): per control
    step, the time after it, the true |E_p| (m), the applied command (c_cmd, w_des) and the
    reference speed |v_ref| at that time; ``crash`` is the ``quadzen.Crash`` code (0 none).
    The first ``warmup`` steps are the scenario's warm-up, which E_a leaves out."""

    policy: str
    scenario: str
    seed: int
    t: F32
    e_p: F32
    command: F32
    ref_speed: F32
    crash: int
    warmup: int = 0


def _merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def fly(
    policy: Policy,
    scenario: str,
    seeds: Sequence[int],
    *,
    connection: Connection,
    overrides: Mapping[str, Any] | None = None,
    recording: Recording | None = None,
) -> list[FlightLog]:
    """Flies ``policy`` on ``scenario`` once per seed and returns the flights in seed order;
    with ``recording``, the server logs the first seed's flight into it."""
    n = len(seeds)
    envs = TrackVectorEnv(
        n,
        scenario,
        overrides=_merge(overrides or {}, policy.overrides),
        action_mode=policy.action_mode,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        connection=connection,
        rerun=None if recording is None else f"save={recording.part(policy.name, scenario)}",
        view_run=None if recording is None else policy.name,
        recording_id=None if recording is None else recording.recording_id,
    )
    try:
        name = envs.scenario_name
        dim = len(envs.observation_names)
        if policy.observation_dim is not None and policy.observation_dim != dim:
            raise PolicyError(
                f"policy {policy.name!r} takes observations of {policy.observation_dim} values; "
                f"scenario {name!r} in {policy.action_mode} mode gives {dim}"
            )
        steps, warmup = envs.max_episode_steps, envs.warmup_steps
        t = np.zeros((steps, n), np.float32)
        e_p = np.zeros((steps, n), np.float32)
        command = np.zeros((steps, n, 4), np.float32)
        speed = np.zeros((steps, n), np.float32)
        length = np.full(n, steps)
        crash = np.zeros(n, np.int64)
        live = np.ones(n, dtype=bool)
        obs, _ = envs.reset(seed=list(seeds))
        for k in range(steps):
            obs, _, terminated, truncated, info = envs.step(policy.actions(obs))
            t[k], e_p[k], command[k], speed[k] = info["t"], info["e_p"], info["command"], info["ref_speed"]
            ended = live & (terminated | truncated)
            length[ended] = k + 1
            crash[ended & terminated] = info["crash"][ended & terminated]
            live &= ~ended
            if not live.any():
                break
    finally:
        envs.close()
    return [
        FlightLog(
            policy=policy.name,
            scenario=name,
            seed=int(s),
            t=t[: length[i], i].copy(),
            e_p=e_p[: length[i], i].copy(),
            command=command[: length[i], i].copy(),
            ref_speed=speed[: length[i], i].copy(),
            crash=int(crash[i]),
            warmup=warmup,
        )
        for i, s in enumerate(seeds)
    ]
