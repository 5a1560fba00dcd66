"""A server-side handle of N envs: make, reset, step and close, with replies as arrays.

Both ``TrackEnv`` and ``TrackVectorEnv`` are thin layers over this class."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import warnings
import weakref
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from quadzen import _checks, _wire
from quadzen._transport import (
    DEFAULT_ENDPOINT,
    DEFAULT_SERVER_ID,
    Connection,
    Link,
    PendingReply,
    acquire_shared,
    release_shared,
)
from quadzen._viewer import server_side_save
from quadzen.codes import Autoreset, Camera
from quadzen.errors import (
    EnvClosed,
    ForeignReply,
    InvalidArgument,
    InvalidArgumentType,
    ScenarioWarning,
    ServerLost,
    ServerUnavailable,
)

AUTORESET_CODES = {m.name.lower(): m for m in Autoreset}
CAMERA_CODES = {m.name.lower(): m for m in Camera}
#: Frame sides the server draws, pixels.
FRAME_SIDES = (16, 1024)
#: The wire's action dtype: an array already of it is sent as its bytes.
_F32LE = np.dtype("<f4")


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
    """The overrides JSON of a make request, with ``action_mode`` folded into ``[env]``."""
    over = _checks.overrides(overrides)
    mode = _checks.optional_str(action_mode, "action_mode")
    if mode is not None:
        env = over.setdefault("env", {})
        if not isinstance(env, dict):
            raise InvalidArgumentType(
                f"overrides['env'] must be a mapping to take action_mode, got {type(env).__name__} {env!r}"
            )
        env["action_mode"] = mode
    # allow_nan=False: the checks above refuse NaN already, and JSON must never carry one.
    return json.dumps(over, allow_nan=False) if over else ""


def frame_options(width: object, height: object, camera: object) -> tuple[int, int, str]:
    """Checked ``width``, ``height`` and ``camera`` of ``rgb_array`` frames."""
    if camera not in CAMERA_CODES:
        raise InvalidArgument(f"camera must be one of {sorted(CAMERA_CODES)}, got {camera!r}")
    w = _checks.int_in_range(width, "width", *FRAME_SIDES)
    h = _checks.int_in_range(height, "height", *FRAME_SIDES)
    return w, h, str(camera)


def check_action_dtype(a: npt.NDArray[Any]) -> None:
    """Raises ``InvalidArgumentType`` unless ``a`` holds real numbers."""
    if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
        raise InvalidArgumentType(f"action must hold real numbers, got dtype {a.dtype}")


def _free(connection: Connection, link: Link, handle: int, shared: bool, pid: int, send: bool) -> bool:
    """Closes a handle on the server (from ``close`` or, for an env dropped without one, its
    finalizer); whether the server confirmed. Never from a forked child: the handle is its
    parent's. Not sent for a lost server (it would wait out the timeout on a dead link)."""
    if os.getpid() != pid:
        return False
    closed = False
    if send:
        try:
            link.request("close", _wire.encode_close(handle))
            closed = True
        except Exception:
            pass  # the server may already be gone; nothing is left to free then
    if shared:
        release_shared(connection)
    return closed


class PendingBatch:
    """A reset or step sent on a handle: ``wait()`` returns its ``BatchReply``."""

    __slots__ = ("_handle", "_op", "_pending")

    def __init__(self, handle: EnvHandle, op: str, pending: PendingReply) -> None:
        self._handle, self._op, self._pending = handle, op, pending

    def wait(self) -> _wire.BatchReply:
        try:
            return self._handle.decoder.decode(self._pending.wait())
        except (ServerUnavailable, ForeignReply) as e:
            raise self._handle.lost(self._op, e) from e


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
        server_id: str | None,
        timeout: float,
        viewer: str = "",
        view_envs: Sequence[int] = (),
        view_run: str | None = None,
        recording_id: str | None = None,
        first_env: int = 0,
    ) -> None:
        # Every argument is checked before a connection is acquired: a bad one must neither
        # start an embedded server nor reach the wire encoder.
        num_envs = _checks.num_envs(num_envs)
        timeout = _checks.timeout(timeout)
        if autoreset not in AUTORESET_CODES:
            raise InvalidArgument(f"autoreset must be one of {sorted(AUTORESET_CODES)}, got {autoreset!r}")
        make_seed = 0 if seed is None else _checks.seed(seed)
        overrides_json = merged_overrides(overrides, action_mode)
        # The server bounds the viewed envs only when viewing; the wire's u32 always.
        view = _checks.env_indices(view_envs, num_envs if viewer else _checks.U32_MAX + 1, "render_envs")
        text, inline = scenario_source(scenario)
        viewer, self._save_target = server_side_save(viewer)
        sid = _checks.server_id(server_id)
        if connection is not None:
            self.connection = connection
        else:
            self.connection = acquire_shared(
                endpoint or DEFAULT_ENDPOINT, sid or DEFAULT_SERVER_ID, timeout, spawn=endpoint is None
            )
        self._shared = shared = connection is None
        #: Where env 0 of this handle sits in the env it serves (a shard of a vector env).
        self.first_env = first_env
        self.num_envs = num_envs
        try:
            self.link = self.connection.link(sid)
            payload = _wire.encode_make(
                client_id=self.connection.client_id,
                scenario=text,
                inline=inline,
                overrides_json=overrides_json,
                num_envs=num_envs,
                seed=make_seed,
                autoreset=AUTORESET_CODES[autoreset],
                viewer=viewer,
                view_envs=view,
                view_run=view_run or "",
                recording_id=recording_id or "",
            )
            self.spec = _wire.decode_make_reply(self.link.request("make", payload))
        except BaseException:
            if shared:
                release_shared(self.connection)
            raise
        # An env dropped without close() frees its server envs when it is collected, rather
        # than at the server's lease.
        self._lost = False
        self._finalizer = weakref.finalize(
            self, _free, self.connection, self.link, self.spec.handle, shared, os.getpid(), True
        )
        if self.spec.viewer_status:
            warnings.warn(self.spec.viewer_status, stacklevel=3)
        for warning in self.spec.warnings:
            warnings.warn(f"scenario {self.spec.scenario_name!r}: {warning}", ScenarioWarning, stacklevel=3)
        if self._save_target is not None and self.connection.recordings_dir is None:
            warnings.warn(
                f"the server saves this recording as {viewer.removeprefix('save=')} in its --recordings-dir, "
                f"not at {self._save_target}: pass recordings_dir= to quadzen.connect if the server runs "
                "on this machine",
                stacklevel=3,
            )
        self._viewer = viewer
        self.obs_len = self.spec.observation.shape[0]
        self._actions = np.zeros((num_envs, 4), dtype=np.float32)
        self._step_head = _wire.step_head(self.spec.handle, num_envs)
        self.decoder = _wire.BatchDecoder()

    @property
    def server_id(self) -> str:
        return self.link.server_id

    @property
    def env_indices(self) -> range:
        """The envs this handle holds, as indices of the env it serves."""
        return range(self.first_env, self.first_env + self.num_envs)

    def reset(
        self, seeds: Sequence[int] | None = None, mask: npt.ArrayLike | None = None
    ) -> _wire.BatchReply:
        return self.send_reset(seeds, mask).wait()

    def send_reset(
        self, seeds: Sequence[int] | None = None, mask: npt.ArrayLike | None = None
    ) -> PendingBatch:
        checked = None if seeds is None else _checks.seeds(seeds, "seeds")
        payload = _wire.encode_reset(self.spec.handle, checked, mask)
        return PendingBatch(self, "reset", self._send("reset", payload))

    def step(self, actions: npt.ArrayLike) -> _wire.BatchReply:
        # send_step(actions).wait() without its two objects: this is the hot path at small N.
        payload = self._step_payload(actions)
        self.check_open("step")
        try:
            return self.decoder.decode(self.link.request("step", payload))
        except (ServerUnavailable, ForeignReply) as e:
            raise self.lost("step", e) from e

    def _send(self, op: str, payload: bytes) -> PendingReply:
        self.check_open(op)
        return self.link.send(op, payload)

    def check_open(self, op: str) -> None:
        """Raises for a handle that takes no more calls: its server was lost, or it was closed."""
        if self._lost:
            raise self.lost(op, None)
        if not self._finalizer.alive:
            raise EnvClosed(f"{op}: this env is closed (close() was called); make a new one")

    def lost(self, op: str, cause: BaseException | None) -> ServerLost:
        """The error for a server that went away holding this handle's envs. The handle is
        freed here, without a request (the server is gone, or its link is). A server that is
        gone or was replaced (restarted under its id) has its link dropped, so that the next
        ``make`` says hello to whoever serves the id now; a server that only did not answer in
        time keeps it, with the connection's other envs on it."""
        indices = self.env_indices
        span = f"env {indices[0]}" if len(indices) == 1 else f"envs {indices[0]}..{indices[-1]}"
        if self._lost:
            return ServerLost(
                f"{op}: the quadzen server `{self.server_id}` was lost earlier, with {span} of this env; "
                "make a new env",
                self.server_id,
                indices,
            )
        self._lost = True
        self._finalizer.detach()
        if isinstance(cause, ForeignReply) or getattr(cause, "no_route", False):
            self.connection.forget(self.server_id)
        else:
            # Sent, not waited for: a server that is only slow frees the envs when it gets to it.
            with contextlib.suppress(Exception):
                self.link.send("close", _wire.encode_close(self.spec.handle))
        _free(self.connection, self.link, self.spec.handle, self._shared, os.getpid(), False)
        why = str(cause).removeprefix(f"{op}: ")
        return ServerLost(
            f"{op}: lost the quadzen server `{self.server_id}`, which held {span} of this env: {why}",
            self.server_id,
            indices,
        )

    def send_step(self, actions: npt.ArrayLike) -> PendingBatch:
        """Checks and sends a step without waiting for its reply (``.wait()`` returns what
        ``step`` would)."""
        return PendingBatch(self, "step", self._send("step", self._step_payload(actions)))

    def _step_payload(self, actions: npt.ArrayLike) -> bytes:
        """The step request of ``actions``, or the error that names what is wrong with them."""
        a = np.asarray(actions)
        fits = a.size == self.num_envs * 4 and (a.ndim == 1 or (a.ndim == 2 and a.shape[1] == 4))
        if fits and a.dtype is _F32LE:
            # The common case, checked cheaply (tobytes lays out any strides in C order); the
            # server rejects NaN/inf itself.
            return self._step_head + a.tobytes()
        # The type first: a string or an object is no action of any shape.
        check_action_dtype(a)
        if a.shape not in ((self.num_envs, 4), (self.num_envs * 4,)):
            raise InvalidArgument(
                f"action shape {a.shape} does not fit {self.num_envs} envs x 4 "
                f"(expected {(self.num_envs, 4)})"
            )
        target = self._actions.reshape(a.shape)
        if a.dtype.kind == "f" and a.dtype.itemsize > 4:
            # Only a wider float can overflow float32; the cast's warning is replaced by an
            # error naming the element, since the server would see an inf nobody sent.
            with np.errstate(over="ignore"):
                np.copyto(target, a, casting="unsafe")
            _checks.float32_actions(a, self._actions)
        else:
            np.copyto(target, a, casting="unsafe")
        return _wire.encode_step(self.spec.handle, self._actions)

    def render(self, env: int, width: int, height: int, camera: str) -> npt.NDArray[np.uint8]:
        """A height x width x 3 RGB frame of env ``env`` now, drawn by the server; a writable
        array of its own."""
        w, h, camera = frame_options(width, height, camera)
        payload = _wire.encode_render(self.spec.handle, env, w, h, CAMERA_CODES[camera])
        try:
            frame = _wire.decode_render_reply(self._send("render", payload).wait()).rgb
        except (ServerUnavailable, ForeignReply) as e:
            raise self.lost("render", e) from e
        # RecordVideo and friends keep frames in lists: each must own its pixels.
        return frame.copy()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def close(self) -> None:
        """Frees the envs on the server; harmless to call again."""
        if self._finalizer.alive and self._finalizer():
            self._collect_recording()

    def _collect_recording(self) -> None:
        """Moves a recording the server saved on this machine to the path it was asked for.
        The server flushed and closed the file before it answered ``close``."""
        folder = self.connection.recordings_dir
        if self._save_target is None or folder is None:
            return
        saved = folder / self._viewer.removeprefix("save=")
        if saved.is_file():
            self._save_target.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(saved, self._save_target)
