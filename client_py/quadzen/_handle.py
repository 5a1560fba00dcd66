"""A server-side handle of N envs: make, reset, step and close, with replies as arrays.

Both ``TrackEnv`` and ``TrackVectorEnv`` are thin layers over this class."""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from quadzen import _wire
from quadzen._transport import DEFAULT_ENDPOINT, DEFAULT_SERVER_ID, Connection, acquire_shared, release_shared

AUTORESET_CODES = {"next_step": 0, "same_step": 1, "disabled": 2}


def scenario_source(scenario: str | Path) -> tuple[str, bool]:
    """A built-in name, a path to a TOML file, or TOML text -> (text or name, inline)."""
    if isinstance(scenario, Path) or str(scenario).endswith(".toml"):
        path = Path(scenario)
        if not path.is_file():
            raise FileNotFoundError(f"scenario file {path} does not exist")
        return path.read_text(), True
    if "\n" in scenario or "=" in scenario:
        return scenario, True
    return scenario, False


def merged_overrides(overrides: Mapping[str, Any] | None, action_mode: str | None) -> str:
    over: dict[str, Any] = {k: dict(v) if isinstance(v, Mapping) else v for k, v in (overrides or {}).items()}
    if action_mode is not None:
        env = over.setdefault("env", {})
        if not isinstance(env, dict):
            raise TypeError("overrides['env'] must be a mapping")
        env["action_mode"] = action_mode
    return json.dumps(over) if over else ""


class EnvHandle:
    """N envs on a server. Arrays returned are read-only views into the reply."""

    def __init__(
        self,
        *,
        num_envs: int,
        scenario: str | Path,
        overrides: Mapping[str, Any] | None,
        action_mode: str | None,
        seed: int | None,
        autoreset: str,
        connection: Connection | None,
        endpoint: str | None,
        server_id: str,
        timeout: float,
        viewer: str = "",
        view_envs: Sequence[int] = (),
        view_run: str | None = None,
        recording_id: str | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if autoreset not in AUTORESET_CODES:
            raise ValueError(f"autoreset must be one of {sorted(AUTORESET_CODES)}, got {autoreset!r}")
        self._shared = connection is None
        self.connection = connection or acquire_shared(
            endpoint or DEFAULT_ENDPOINT, server_id or DEFAULT_SERVER_ID, timeout, spawn=endpoint is None
        )
        self._closed = False
        try:
            text, inline = scenario_source(scenario)
            payload = _wire.encode_make(
                client_id=self.connection.client_id,
                scenario=text,
                inline=inline,
                overrides_json=merged_overrides(overrides, action_mode),
                num_envs=num_envs,
                seed=0 if seed is None else int(seed),
                autoreset=AUTORESET_CODES[autoreset],
                viewer=viewer,
                view_envs=[int(i) for i in view_envs],
                view_run=view_run or "",
                recording_id=recording_id or "",
            )
            self.spec = _wire.decode_make_reply(self.connection.request("make", payload))
        except BaseException:
            self._release()
            raise
        if self.spec.viewer_status:
            warnings.warn(self.spec.viewer_status, stacklevel=3)
        self.num_envs = num_envs
        self.obs_len = self.spec.observation.shape[0]
        self._actions = np.zeros((num_envs, 4), dtype=np.float32)

    def reset(
        self, seeds: Sequence[int] | None = None, mask: npt.ArrayLike | None = None
    ) -> _wire.BatchReply:
        payload = _wire.encode_reset(self.spec.handle, None if seeds is None else list(seeds), mask)
        return _wire.decode_batch_reply(self.connection.request("reset", payload))

    def step(self, actions: npt.ArrayLike) -> _wire.BatchReply:
        a = np.asarray(actions)
        fits = a.size == self.num_envs * 4 and (a.ndim == 1 or (a.ndim == 2 and a.shape[1] == 4))
        if fits and a.dtype == np.float32 and a.flags.c_contiguous:
            # The common case, checked cheaply; the server rejects NaN/inf itself.
            return _wire.decode_batch_reply(
                self.connection.request("step", _wire.encode_step(self.spec.handle, a))
            )
        if a.shape not in ((self.num_envs, 4), (self.num_envs * 4,)) and not (
            self.num_envs == 1 and a.shape == (4,)
        ):
            raise ValueError(
                f"action shape {a.shape} does not fit {self.num_envs} envs x 4 "
                f"(expected {(self.num_envs, 4)})"
            )
        if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
            raise TypeError(f"actions must be real numbers, got dtype {a.dtype}")
        if a.dtype == np.float32 and a.flags.c_contiguous:
            flat = a
        else:
            np.copyto(self._actions.reshape(a.shape), a, casting="unsafe")
            flat = self._actions
        return _wire.decode_batch_reply(
            self.connection.request("step", _wire.encode_step(self.spec.handle, flat))
        )

    def close(self) -> None:
        """Frees the envs on the server; harmless to call again."""
        if self._closed:
            return
        self._closed = True
        try:
            self.connection.request("close", _wire.encode_close(self.spec.handle))
        except Exception:
            # The server may already be gone; nothing is left to free then.
            pass
        finally:
            self._release()

    def _release(self) -> None:
        if self._shared:
            self._shared = False
            release_shared(self.connection)
